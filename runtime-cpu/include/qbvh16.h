/* qbvh16.h - the C API of the qbvh16 CPU runtime, for apps in C and other languages.
 *
 * A scene is an opaque handle: open it from a file or from bytes, ask what it holds, trace
 * rays against it from any number of threads, close it. Every call returns a status; on an
 * error the message stays readable with qbvh16_last_error() until the same thread's next
 * failing call. Untrusted files are safe to open: every structural check of the format is run
 * before anything is used (spec/qbvh16.md, "Reader checks").
 *
 *   qbvh16_scene* scene;
 *   if (qbvh16_open("model.qbvh16", &scene) != QBVH16_OK) { puts(qbvh16_last_error()); return 1; }
 *   qbvh16_trace(scene, rays, hits, count, 0, 0);   closest hits, all cores
 *   qbvh16_close(scene);
 */
#ifndef QBVH16_H
#define QBVH16_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef struct qbvh16_scene qbvh16_scene;

typedef enum qbvh16_status {
  QBVH16_OK = 0,
  QBVH16_ERROR_IO = 1,        /* the file cannot be opened or read */
  QBVH16_ERROR_FORMAT = 2,    /* not a valid qbvh16 file; the message says why */
  QBVH16_ERROR_ARGUMENT = 3,  /* a null pointer where one is not allowed */
  QBVH16_ERROR_MEMORY = 4     /* out of memory */
} qbvh16_status;

/* Layout-compatible with the .npy ray and hit records of the spec. */
typedef struct qbvh16_ray {
  float org[3];
  float tmin;
  float dir[3];
  float tmax;
} qbvh16_ray;

typedef struct qbvh16_hit {
  float t;       /* +inf on a miss */
  float u, v;    /* barycentric weights of the triangle's second and third vertices */
  uint32_t prim; /* hit id; 0xFFFFFFFF on a miss */
} qbvh16_hit;

typedef enum qbvh16_mode { QBVH16_MODE_FLOAT = 0, QBVH16_MODE_PAPER = 1, QBVH16_MODE_WATERTIGHT = 2 } qbvh16_mode;

typedef struct qbvh16_info {
  uint16_t version_major, version_minor;
  qbvh16_mode mode;
  uint64_t triangles;   /* triangles the file holds */
  uint64_t primitives;  /* quads (quantized modes) or triangles (float mode) */
  uint64_t file_bytes;
  double scene_min[3], scene_max[3];
} qbvh16_info;

/* *out receives a new scene, or NULL on failure. */
qbvh16_status qbvh16_open(const char* path, qbvh16_scene** out);
/* Copies `size` bytes; `name` is used in messages (may be NULL). */
qbvh16_status qbvh16_open_memory(const void* bytes, uint64_t size, const char* name, qbvh16_scene** out);
/* NULL is allowed. */
void qbvh16_close(qbvh16_scene* scene);

qbvh16_status qbvh16_get_info(const qbvh16_scene* scene, qbvh16_info* out);

/* Traces rays[0..count) into hits[0..count): closest hits (any_hit = 0) or any hit (shadow
 * rays). threads = 0 uses every core; the hits are the same for every thread count. */
qbvh16_status qbvh16_trace(const qbvh16_scene* scene, const qbvh16_ray* rays, qbvh16_hit* hits, uint64_t count,
                           int any_hit, unsigned threads);

/* The material of hit id `id` (a hit's `prim`) into *out: the source's material index, from
 * MaterialIds or, in a clustered file (format 1.4), ClusterMaterials; 0 in a scene of one
 * material. QBVH16_ERROR_ARGUMENT for an id the scene cannot return. */
qbvh16_status qbvh16_material(const qbvh16_scene* scene, uint32_t id, uint32_t* out);

/* The message of this thread's last failed call ("" if none); valid until its next failure. */
const char* qbvh16_last_error(void);
const char* qbvh16_status_string(qbvh16_status status);

#ifdef __cplusplus
}
#endif

#endif /* QBVH16_H */
