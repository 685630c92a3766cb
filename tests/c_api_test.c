/* c_api_test.c - the C API from C: open, info, trace, errors. Prints "N passed, M failed".
 *   c_api_test FILE.qbvh16 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "qbvh16.h"

static int passed, failed;

#define CHECK(cond)                                                 \
  do {                                                              \
    if (cond) {                                                     \
      ++passed;                                                     \
    } else {                                                        \
      ++failed;                                                     \
      fprintf(stderr, "%s:%d: check failed: %s\n", __FILE__, __LINE__, #cond); \
    }                                                               \
  } while (0)

int main(int argc, char** argv) {
  if (argc != 3) {
    fprintf(stderr, "usage: c_api_test FILE.qbvh16 MULTI_MATERIAL.qbvh16\n");
    return 2;
  }
  qbvh16_scene* scene = NULL;
  CHECK(qbvh16_open(argv[1], &scene) == QBVH16_OK);
  CHECK(scene != NULL);

  qbvh16_info info;
  CHECK(qbvh16_get_info(scene, &info) == QBVH16_OK);
  CHECK(info.version_major == 1);
  CHECK(info.triangles > 0 && info.primitives > 0 && info.file_bytes > 0);

  /* Rays straight down through a grid over the scene's bounds: the middle ones hit. */
  enum { N = 64 };
  qbvh16_ray rays[N * N];
  qbvh16_hit closest[N * N], any[N * N];
  for (int j = 0; j < N; ++j)
    for (int i = 0; i < N; ++i) {
      qbvh16_ray* r = &rays[j * N + i];
      r->org[0] = (float)(info.scene_min[0] + (info.scene_max[0] - info.scene_min[0]) * (i + 0.5) / N);
      r->org[1] = (float)(info.scene_max[1] + 1.0);
      r->org[2] = (float)(info.scene_min[2] + (info.scene_max[2] - info.scene_min[2]) * (j + 0.5) / N);
      r->dir[0] = 0.0f;
      r->dir[1] = -1.0f;
      r->dir[2] = 0.0f;
      r->tmin = 0.0f;
      r->tmax = INFINITY;
    }
  CHECK(qbvh16_trace(scene, rays, closest, N * N, 0, 0) == QBVH16_OK);
  CHECK(qbvh16_trace(scene, rays, any, N * N, 1, 1) == QBVH16_OK);
  int hits = 0, consistent = 1;
  for (int k = 0; k < N * N; ++k) {
    hits += closest[k].prim != 0xFFFFFFFFu;
    consistent &= (closest[k].prim == 0xFFFFFFFFu) == (any[k].prim == 0xFFFFFFFFu);
    consistent &= closest[k].prim != 0xFFFFFFFFu || isinf(closest[k].t);
    consistent &= closest[k].prim == 0xFFFFFFFFu || any[k].t >= closest[k].t;
  }
  CHECK(hits > N * N / 10);
  CHECK(consistent);

  /* Errors: a status, a message naming the problem, and no handle. */
  qbvh16_scene* none = scene;
  CHECK(qbvh16_open("/nonexistent/x.qbvh16", &none) == QBVH16_ERROR_IO);
  CHECK(none == NULL);
  CHECK(strstr(qbvh16_last_error(), "/nonexistent/x.qbvh16") != NULL);
  const char garbage[200] = "not a qbvh16 file";
  CHECK(qbvh16_open_memory(garbage, sizeof garbage, "garbage", &none) == QBVH16_ERROR_FORMAT);
  CHECK(strstr(qbvh16_last_error(), "garbage: not a qbvh16 file") != NULL);
  CHECK(qbvh16_trace(NULL, rays, closest, 1, 0, 0) == QBVH16_ERROR_ARGUMENT);
  CHECK(qbvh16_get_info(scene, NULL) == QBVH16_ERROR_ARGUMENT);

  /* Materials: one in the first file (0 for every id); the second, a clustered grid of four
   * quads with three materials in one palette, names each of them. */
  uint32_t material = 7;
  CHECK(qbvh16_material(scene, 0, &material) == QBVH16_OK && material == 0);
  CHECK(qbvh16_material(scene, (uint32_t)(2 * info.primitives), &material) == QBVH16_ERROR_ARGUMENT);
  CHECK(strstr(qbvh16_last_error(), "out of range") != NULL);
  CHECK(qbvh16_material(NULL, 0, &material) == QBVH16_ERROR_ARGUMENT);
  qbvh16_scene* grid = NULL;
  CHECK(qbvh16_open(argv[2], &grid) == QBVH16_OK);
  if (grid) {
    qbvh16_info grid_info;
    CHECK(qbvh16_get_info(grid, &grid_info) == QBVH16_OK);
    unsigned seen = 0, valid = 1;
    for (uint32_t id = 0; id < 2 * grid_info.primitives; ++id) {
      valid &= qbvh16_material(grid, id, &material) == QBVH16_OK && material < 3;
      if (material < 3) seen |= 1u << material;
    }
    CHECK(valid);
    CHECK(seen == 7u);
    qbvh16_close(grid);
  }
  CHECK(strcmp(qbvh16_status_string(QBVH16_ERROR_FORMAT), "not a valid qbvh16 file") == 0);

  qbvh16_close(scene);
  qbvh16_close(NULL);
  printf("%d passed, %d failed\n", passed, failed);
  return failed ? 1 : 0;
}
