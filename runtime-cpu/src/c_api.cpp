// c_api.cpp - qbvh16.h over the C++ runtime: exceptions become status codes and a
// thread-local message, so none crosses the C boundary.
#include "qbvh16.h"

#include <new>
#include <string>

#include "qbvh16/scene.h"

struct qbvh16_scene {
  qbvh16::Scene scene;
};

namespace {

thread_local std::string last_error;

qbvh16_status fail(qbvh16_status status, std::string message) {
  last_error = std::move(message);
  return status;
}

static_assert(sizeof(qbvh16_ray) == sizeof(qbvh16::Ray), "qbvh16_ray mirrors qbvh16::Ray");
static_assert(sizeof(qbvh16_hit) == sizeof(qbvh16::Hit), "qbvh16_hit mirrors qbvh16::Hit");

// Runs `open`, turning what it throws into a status.
template <class Open>
qbvh16_status open_with(qbvh16_scene** out, const Open& open) {
  if (!out) return fail(QBVH16_ERROR_ARGUMENT, "qbvh16_open: out is NULL");
  *out = nullptr;
  try {
    *out = new qbvh16_scene{open()};
    return QBVH16_OK;
  } catch (const qbvh16::LoadError& e) {
    const std::string what = e.what();
    const bool io = what.find("cannot open") != std::string::npos || what.find("read error") != std::string::npos;
    return fail(io ? QBVH16_ERROR_IO : QBVH16_ERROR_FORMAT, what);
  } catch (const std::bad_alloc&) {
    return fail(QBVH16_ERROR_MEMORY, "out of memory");
  }
}

}  // namespace

extern "C" {

qbvh16_status qbvh16_open(const char* path, qbvh16_scene** out) {
  if (!path) return fail(QBVH16_ERROR_ARGUMENT, "qbvh16_open: path is NULL");
  return open_with(out, [&] { return qbvh16::Scene::load(path); });
}

qbvh16_status qbvh16_open_memory(const void* bytes, uint64_t size, const char* name, qbvh16_scene** out) {
  if (!bytes && size) return fail(QBVH16_ERROR_ARGUMENT, "qbvh16_open_memory: bytes is NULL");
  return open_with(out, [&] { return qbvh16::Scene::from_bytes(bytes, size, name ? name : "(memory)"); });
}

void qbvh16_close(qbvh16_scene* scene) { delete scene; }

qbvh16_status qbvh16_get_info(const qbvh16_scene* scene, qbvh16_info* out) {
  if (!scene || !out) return fail(QBVH16_ERROR_ARGUMENT, "qbvh16_get_info: NULL argument");
  const qbvh16::FileHeader& h = scene->scene.header();
  out->version_major = h.version_major;
  out->version_minor = h.version_minor;
  out->mode = !(h.feature_flags & qbvh16::kFeatureQuantized) ? QBVH16_MODE_FLOAT
              : (h.feature_flags & qbvh16::kFeatureWatertight) ? QBVH16_MODE_WATERTIGHT
                                                               : QBVH16_MODE_PAPER;
  out->triangles = h.triangle_count;
  out->primitives = h.primitive_count;
  out->file_bytes = scene->scene.file_size();
  for (int a = 0; a < 3; ++a) {
    out->scene_min[a] = h.scene_min[a];
    out->scene_max[a] = h.scene_max[a];
  }
  return QBVH16_OK;
}

qbvh16_status qbvh16_trace(const qbvh16_scene* scene, const qbvh16_ray* rays, qbvh16_hit* hits, uint64_t count,
                           int any_hit, unsigned threads) {
  if (!scene || ((!rays || !hits) && count)) return fail(QBVH16_ERROR_ARGUMENT, "qbvh16_trace: NULL argument");
  try {
    scene->scene.trace(reinterpret_cast<const qbvh16::Ray*>(rays), reinterpret_cast<qbvh16::Hit*>(hits), count,
                       any_hit != 0, threads);
  } catch (const std::bad_alloc&) {
    return fail(QBVH16_ERROR_MEMORY, "out of memory");
  } catch (const std::exception& e) {  // thread creation
    return fail(QBVH16_ERROR_MEMORY, e.what());
  }
  return QBVH16_OK;
}

qbvh16_status qbvh16_material(const qbvh16_scene* scene, uint32_t id, uint32_t* out) {
  if (!scene || !out) return fail(QBVH16_ERROR_ARGUMENT, "qbvh16_material: NULL argument");
  if (id >= scene->scene.id_count())
    return fail(QBVH16_ERROR_ARGUMENT, "qbvh16_material: hit id " + std::to_string(id) + " out of range (the scene has " +
                                           std::to_string(scene->scene.id_count()) + ")");
  *out = scene->scene.material(id);
  return QBVH16_OK;
}

const char* qbvh16_last_error(void) { return last_error.c_str(); }

const char* qbvh16_status_string(qbvh16_status status) {
  switch (status) {
    case QBVH16_OK: return "ok";
    case QBVH16_ERROR_IO: return "cannot read the file";
    case QBVH16_ERROR_FORMAT: return "not a valid qbvh16 file";
    case QBVH16_ERROR_ARGUMENT: return "invalid argument";
    case QBVH16_ERROR_MEMORY: return "out of memory";
  }
  return "unknown status";
}

}  // extern "C"
