// module.cpp - qbvh16._core: the compiler, the CPU runtime and the validator for Python.
//
// A thin layer: every option, check and message is the library's own, so a Python caller gets
// the bytes, hits and errors that the `qbvh16` program gives for the same input. The public
// interface, with its NumPy conventions and docstrings, is the pure-Python package around this
// (python/qbvh16/__init__.py). Arrays cross without copies where their layout allows: rays are
// read and hits written in place, as the runtime's Ray and Hit records match the rows of
// (N, 8) float32 and (t, u, v, prim) arrays byte for byte (qbvh16/ray.h).
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstring>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>
#include <type_traits>
#include <vector>

#include "compile.h"
#include "link.h"
#include "import/import.h"
#include "option_names.h"
#include "qbvh16/atomic_file.h"
#include "qbvh16/scene.h"
#include "rays.h"
#include "scene_info.h"
#include "validate.h"
#include "writer.h"

#if QBVH16_WITH_CUDA
#include "qbvh16/cuda/device_scene.h"
#endif

namespace nb = nanobind;
using namespace nb::literals;

namespace qbvh16::python {
namespace {

// The package's exceptions (qbvh16.Error and below), created at import.
PyObject* g_error = nullptr;         // base of all of them
PyObject* g_load_error = nullptr;    // a .qbvh16 file that cannot be used
PyObject* g_compile_error = nullptr; // a mesh that cannot be read, or a format limit passed
PyObject* g_write_error = nullptr;   // an output that cannot be written
PyObject* g_cuda_error = nullptr;    // a CUDA call that failed

void translate(const std::exception_ptr& p, void*) {
  try {
    std::rethrow_exception(p);
  } catch (const LoadError& e) {
    PyErr_SetString(g_load_error, e.what());
  } catch (const compiler::ImportError& e) {
    PyErr_SetString(g_compile_error, e.what());
  } catch (const compiler::WriteError& e) {
    PyErr_SetString(g_compile_error, e.what());
  } catch (const WriteFileError& e) {
    PyErr_SetString(g_write_error, e.what());
  } catch (const compiler::LinkError& e) {
    PyErr_SetString(g_compile_error, e.what());
  } catch (const std::out_of_range& e) {  // an instance or object index
    PyErr_SetString(PyExc_IndexError, e.what());
  } catch (const std::logic_error& e) {  // compiler::OptionError, tools::ray_set's kind; a one-level
                                         // call on an instanced scene
    PyErr_SetString(PyExc_ValueError, e.what());
#if QBVH16_WITH_CUDA
  } catch (const cuda::CudaError& e) {
    PyErr_SetString(g_cuda_error, e.what());
#endif
  }
}

// The compiler's options from the package's keyword arguments (already checked for names and
// types by the Python layer; values are checked here, by the library's own parsers).
compiler::CompileOptions compile_options(const nb::dict& d) {
  compiler::CompileOptions o;
  o.threads = 0;  // all cores unless the caller says
  for (auto [key, value] : d) {
    const std::string k = nb::cast<std::string>(key);
    if (k == "mode") o.mode = compiler::parse_mode(nb::cast<std::string>(value));
    else if (k == "nodes") o.nodes = compiler::parse_node_layout(nb::cast<std::string>(value));
    else if (k == "leaves") o.leaves = compiler::parse_leaf_layout(nb::cast<std::string>(value));
    else if (k == "frame") o.frame = compiler::parse_frame_policy(nb::cast<std::string>(value));
    else if (k == "node_width") o.node_width = nb::cast<uint32_t>(value);
    else if (k == "leaf_size") o.leaf_size = nb::cast<uint32_t>(value);
    else if (k == "threads") o.threads = nb::cast<unsigned>(value);
    else if (k == "sah_bins") o.sah_bins = nb::cast<uint32_t>(value);
    else if (k == "subdivide") o.subdivide = nb::cast<unsigned>(value);
    else if (k == "keep_ids") o.keep_ids = nb::cast<bool>(value);
    else if (k == "max_error") o.max_error = nb::cast<double>(value);
    else if (k == "max_error_relative") o.max_error_relative = nb::cast<double>(value);
    else if (k == "memory_limit") o.memory_limit = compiler::parse_size(nb::cast<std::string>(value), "memory_limit");
    else if (k == "resource_roots") o.resource_roots = nb::cast<std::vector<std::string>>(value);
    else if (k == "source_name") o.source_name = nb::cast<std::string>(value);
    else if (k == "flatten") o.flatten = nb::cast<bool>(value);
    else throw nb::type_error(("compile: unknown option '" + k + "'").c_str());
  }
  if (o.threads == 0) o.threads = std::max(1u, std::thread::hardware_concurrency());
  return o;
}

// The program's `compile` after the compile itself: the file written atomically (nothing left
// behind on failure) or its bytes returned, and the report `--json` prints.
nb::tuple finish_compile(std::vector<uint8_t> bytes, compiler::CompileStats& stats,
                         const compiler::CompileOptions& options, const std::optional<std::string>& output) {
  nb::object data = nb::none();
  if (output) {
    nb::gil_scoped_release release;
    write_file(bytes, *output);
  } else {
    data = nb::bytes(reinterpret_cast<const char*>(bytes.data()), bytes.size());
  }
  return nb::make_tuple(data, compiler::compile_report(stats, options).dump());
}

nb::tuple compile_files(const std::vector<std::string>& inputs, const nb::dict& options_dict,
                        const std::optional<std::string>& output) {
  const compiler::CompileOptions options = compile_options(options_dict);
  compiler::CompileStats stats;
  std::vector<uint8_t> bytes;
  {
    nb::gil_scoped_release release;
    bytes = compiler::compile_files(inputs, options, &stats);
  }
  return finish_compile(std::move(bytes), stats, options, output);
}

using Positions = nb::ndarray<const double, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu>;
using Indices = nb::ndarray<const int64_t, nb::ndim<1>, nb::c_contig, nb::device::cpu>;

nb::tuple compile_arrays(Positions positions, Indices face_indices, std::optional<Indices> face_sizes,
                         std::optional<Indices> materials, const nb::dict& options_dict,
                         const std::optional<std::string>& output, const std::string& name) {
  compiler::CompileOptions options = compile_options(options_dict);
  compiler::MeshArrays a;
  a.positions = positions.data();
  a.vertex_count = positions.shape(0);
  a.face_indices = face_indices.data();
  a.face_index_count = face_indices.shape(0);
  a.face_count = face_sizes ? face_sizes->shape(0) : face_indices.shape(0) / 3;
  if (face_sizes) a.face_sizes = face_sizes->data();
  if (materials) {
    if (materials->shape(0) != a.face_count)
      throw nb::value_error((name + ": " + std::to_string(materials->shape(0)) + " material ids for " +
                             std::to_string(a.face_count) + " faces")
                                .c_str());
    a.materials = materials->data();
  }
  compiler::CompileStats stats;
  std::vector<uint8_t> bytes;
  {
    nb::gil_scoped_release release;
    bytes = compiler::compile_mesh(compiler::mesh_from_arrays(a, name), options, &stats);
  }
  return finish_compile(std::move(bytes), stats, options, output);
}

using RayRows = nb::ndarray<const float, nb::shape<-1, 8>, nb::c_contig, nb::device::cpu>;
using HitRows = nb::ndarray<float, nb::shape<-1, 4>, nb::c_contig, nb::device::cpu>;
using Ids = nb::ndarray<const uint32_t, nb::ndim<1>, nb::c_contig, nb::device::cpu>;

void trace(const Scene& scene, RayRows rays, HitRows hits, bool any_hit, unsigned threads) {
  if (rays.shape(0) != hits.shape(0)) throw nb::value_error("trace: the hit array has another length than the rays");
  const Ray* r = reinterpret_cast<const Ray*>(rays.data());
  Hit* h = reinterpret_cast<Hit*>(hits.data());
  const uint64_t n = rays.shape(0);
  nb::gil_scoped_release release;
  scene.trace(r, h, n, any_hit, threads);
}

// An instanced scene's hits (InstanceHit, qbvh16/ray.h): (N, 5) rows of 4-byte fields.
using InstanceHitRows = nb::ndarray<float, nb::shape<-1, 5>, nb::c_contig, nb::device::cpu>;

void trace_instances(const Scene& scene, RayRows rays, InstanceHitRows hits, bool any_hit, unsigned threads) {
  if (rays.shape(0) != hits.shape(0)) throw nb::value_error("trace: the hit array has another length than the rays");
  const Ray* r = reinterpret_cast<const Ray*>(rays.data());
  InstanceHit* h = reinterpret_cast<InstanceHit*>(hits.data());
  const uint64_t n = rays.shape(0);
  nb::gil_scoped_release release;
  scene.trace(r, h, n, any_hit, threads);
}

// Hit ids must name triangles of the scene; a miss (kInvalidId) is allowed where `misses` is.
void check_ids(const Scene& scene, const Ids& ids, const char* what) {
  const uint64_t count = scene.id_count();
  for (size_t i = 0; i < ids.shape(0); ++i)
    if (ids.data()[i] >= count && ids.data()[i] != kInvalidId)
      throw nb::index_error((std::string(what) + ": hit id " + std::to_string(ids.data()[i]) + " at " +
                             std::to_string(i) + " is out of range (the scene has " + std::to_string(count) + " ids)")
                                .c_str());
}

// The world-space corners of each hit id's triangle, as the traversal intersected it (NaN for a
// miss or for the absent second triangle of a lone quad).
nb::ndarray<nb::numpy, double, nb::shape<-1, 3, 3>> triangles(const Scene& scene, Ids ids) {
  check_ids(scene, ids, "triangles");
  const size_t n = ids.shape(0);
  double* out = new double[n * 9];
  nb::capsule owner(out, [](void* p) noexcept { delete[] static_cast<double*>(p); });
  {
    nb::gil_scoped_release release;
    for (size_t i = 0; i < n; ++i) {
      const uint32_t id = ids.data()[i];
      if (id == kInvalidId || scene.is_absent(id)) {
        for (int k = 0; k < 9; ++k) out[9 * i + k] = std::numeric_limits<double>::quiet_NaN();
        continue;
      }
      const Triangle t = scene.triangle(id);
      for (int c = 0; c < 3; ++c) {
        const std::array<double, 3> w = scene.to_world(t.p[c]);
        for (int k = 0; k < 3; ++k) out[9 * i + 3 * c + k] = w[k];
      }
    }
  }
  return nb::ndarray<nb::numpy, double, nb::shape<-1, 3, 3>>(out, {n, 3, 3}, owner);
}

// An instanced scene's world-space triangles of (instance, hit id) pairs: as triangles(), each
// through its instance's transform (Scene::world_triangle); NaN for a miss.
nb::ndarray<nb::numpy, double, nb::shape<-1, 3, 3>> world_triangles(const Scene& scene, Ids instances, Ids ids) {
  if (instances.shape(0) != ids.shape(0)) throw nb::value_error("triangles: instances and ids differ in length");
  const size_t n = ids.shape(0);
  double* out = new double[n * 9];
  nb::capsule owner(out, [](void* p) noexcept { delete[] static_cast<double*>(p); });
  for (size_t i = 0; i < n; ++i) {
    if (ids.data()[i] == kInvalidId) {
      for (int k = 0; k < 9; ++k) out[9 * i + k] = std::numeric_limits<double>::quiet_NaN();
      continue;
    }
    const auto w = scene.world_triangle(instances.data()[i], ids.data()[i]);
    for (int c = 0; c < 3; ++c)
      for (int k = 0; k < 3; ++k) out[9 * i + 3 * c + k] = w[size_t(c)][size_t(k)];
  }
  return nb::ndarray<nb::numpy, double, nb::shape<-1, 3, 3>>(out, {n, 3, 3}, owner);
}

nb::ndarray<nb::numpy, uint32_t, nb::ndim<1>> instance_materials(const Scene& scene, Ids instances, Ids ids) {
  if (instances.shape(0) != ids.shape(0)) throw nb::value_error("materials: instances and ids differ in length");
  const size_t n = ids.shape(0);
  uint32_t* out = new uint32_t[n];
  nb::capsule owner(out, [](void* p) noexcept { delete[] static_cast<uint32_t*>(p); });
  for (size_t i = 0; i < n; ++i)
    out[i] = ids.data()[i] == kInvalidId ? kInvalidId : scene.material(instances.data()[i], ids.data()[i]);
  return nb::ndarray<nb::numpy, uint32_t, nb::ndim<1>>(out, {n}, owner);
}

// An instanced scene's instance records as three arrays: object indices, user ids, and the
// (N, 3, 4) float32 object-to-world maps.
nb::tuple instance_records(const Scene& scene) {
  const size_t n = scene.instanced() ? scene.instance_count() : 0;
  uint32_t* objects = new uint32_t[n + 1];
  uint32_t* users = new uint32_t[n + 1];
  float* maps = new float[12 * n + 1];
  nb::capsule own_objects(objects, [](void* p) noexcept { delete[] static_cast<uint32_t*>(p); });
  nb::capsule own_users(users, [](void* p) noexcept { delete[] static_cast<uint32_t*>(p); });
  nb::capsule own_maps(maps, [](void* p) noexcept { delete[] static_cast<float*>(p); });
  for (size_t i = 0; i < n; ++i) {
    const InstanceRecord& r = scene.instance(uint32_t(i));
    objects[i] = r.object;
    users[i] = r.user_id;
    std::memcpy(maps + 12 * i, r.to_world, sizeof r.to_world);
  }
  return nb::make_tuple(nb::ndarray<nb::numpy, uint32_t, nb::ndim<1>>(objects, {n}, own_objects),
                        nb::ndarray<nb::numpy, uint32_t, nb::ndim<1>>(users, {n}, own_users),
                        nb::ndarray<nb::numpy, float, nb::shape<-1, 3, 4>>(maps, {n, 3, 4}, own_maps));
}

using Transforms = nb::ndarray<const double, nb::shape<-1, 3, 4>, nb::c_contig, nb::device::cpu>;

// `qbvh16 link`: objects given as file paths (str) or file bytes, instances as arrays; to a file
// (streamed, atomic) or to bytes.
nb::object link_objects(const nb::list& objects, Ids instance_objects, Transforms transforms, Ids user_ids, unsigned threads,
                const std::optional<std::string>& output, const std::optional<std::vector<std::string>>& names) {
  if (names && names->size() != objects.size()) throw nb::value_error("link: one name an object");
  const size_t n = instance_objects.shape(0);
  if (transforms.shape(0) != n || user_ids.shape(0) != n)
    throw nb::value_error("link: objects, transforms and ids of the instances differ in length");
  std::vector<compiler::LinkInstance> instances(n);
  for (size_t i = 0; i < n; ++i) {
    instances[i].object = instance_objects.data()[i];
    instances[i].user_id = user_ids.data()[i];
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) instances[i].to_world[r][c] = transforms.data()[12 * i + 4 * r + c];
  }
  std::vector<nb::bytes> held;  // the bytes objects, kept alive (immutable) while the link reads them
  held.reserve(objects.size());
  std::vector<compiler::LinkObject> sources;
  for (size_t k = 0; k < objects.size(); ++k) {
    nb::handle o = objects[k];
    if (nb::isinstance<nb::str>(o)) {
      sources.push_back(compiler::object_file(nb::cast<std::string>(o)));
    } else if (nb::isinstance<nb::bytes>(o)) {
      held.push_back(nb::borrow<nb::bytes>(o));
      const auto* bytes = reinterpret_cast<const uint8_t*>(held.back().c_str());
      sources.push_back(compiler::LinkObject{"object " + std::to_string(k), held.back().size(),
                                             [bytes](uint64_t at, uint64_t size, uint8_t* out) {
                                               std::memcpy(out, bytes + at, size);
                                             },
                                             bytes});
    } else {
      throw nb::type_error(("link: object " + std::to_string(k) + " is neither a path nor bytes").c_str());
    }
    if (names) sources.back().name = (*names)[k];
  }
  compiler::LinkOptions options;
  options.threads = threads;
  if (output) {
    {
      nb::gil_scoped_release release;
      AtomicFile out(*output);
      compiler::link_scene(sources, instances, options,
                           compiler::LinkSink{[&](const uint8_t* d, uint64_t size) { out.append(d, size); },
                                              [&](uint64_t at, const uint8_t* d, uint64_t size) { out.patch(at, d, size); },
                                              nullptr});
      out.commit();
    }
    return nb::none();
  }
  // Written straight into the Python bytes object, made at the file's size once it is known.
  PyObject* result = nullptr;
  uint64_t written = 0;
  try {
    nb::gil_scoped_release release;
    compiler::link_scene(
        sources, instances, options,
        compiler::LinkSink{[&](const uint8_t* d, uint64_t size) {
                             std::memcpy(PyBytes_AS_STRING(result) + written, d, size);
                             written += size;
                           },
                           [&](uint64_t at, const uint8_t* d, uint64_t size) {
                             std::memcpy(PyBytes_AS_STRING(result) + at, d, size);
                           },
                           [&](uint64_t size) {
                             nb::gil_scoped_acquire acquire;
                             result = PyBytes_FromStringAndSize(nullptr, Py_ssize_t(size));
                             if (!result) throw std::bad_alloc();
                           }});
  } catch (...) {
    Py_XDECREF(result);
    throw;
  }
  return nb::steal<nb::bytes>(result);
}

// Per hit id: its material (materials) or its source triangle (source_triangles); kInvalidId
// for a miss.
nb::ndarray<nb::numpy, uint32_t, nb::ndim<1>> per_id(const Scene& scene, Ids ids, bool source_triangle) {
  check_ids(scene, ids, source_triangle ? "source_triangles" : "materials");
  const uint32_t* source = scene.source_triangle_ids();
  if (source_triangle && !source)
    throw nb::value_error("source_triangles: the file has no SourceTriangleIds (compile with keep_ids=True)");
  const size_t n = ids.shape(0);
  uint32_t* out = new uint32_t[n];
  nb::capsule owner(out, [](void* p) noexcept { delete[] static_cast<uint32_t*>(p); });
  for (size_t i = 0; i < n; ++i) {
    const uint32_t id = ids.data()[i];
    out[i] = id == kInvalidId ? kInvalidId : source_triangle ? source[id] : scene.material(id);
  }
  return nb::ndarray<nb::numpy, uint32_t, nb::ndim<1>>(out, {n}, owner);
}

// The ray sets of `qbvh16 rays`, as (N, 8) float32 rows (rays.h).
nb::ndarray<nb::numpy, float, nb::shape<-1, 8>> make_ray_set(const Scene& scene, const std::string& kind, int width,
                                                            int height, uint64_t count, uint64_t seed) {
  std::vector<Ray> rays;
  {
    nb::gil_scoped_release release;
    rays = tools::ray_set(scene, kind, width, height, count, seed);
  }
  auto* owned = new std::vector<Ray>(std::move(rays));
  nb::capsule owner(owned, [](void* p) noexcept { delete static_cast<std::vector<Ray>*>(p); });
  return nb::ndarray<nb::numpy, float, nb::shape<-1, 8>>(reinterpret_cast<float*>(owned->data()),
                                                          {owned->size(), 8}, owner);
}

std::string validate_file(const std::string& path, const std::optional<std::string>& source, uint64_t leak_rays,
                          const std::vector<std::string>& resource_roots) {
  nb::gil_scoped_release release;
  if (!source) return validate::validate_file(path).to_json().dump();
  compiler::ImportOptions import_options;
  import_options.resource_roots = resource_roots;
  compiler::SourceMesh mesh = compiler::import_mesh(*source, import_options);
  const validate::SourceGeometry geometry{std::move(mesh.positions), std::move(mesh.triangles)};
  validate::CrackOptions options;
  options.leak_rays = leak_rays;
  return validate::validate_file(path, geometry, options).to_json().dump();
}

std::string validate_bytes(const nb::bytes& data, const std::string& name) {
  // The validator reads 64-byte-aligned images, as a loaded file is (FileBuffer).
  const FileBuffer image = FileBuffer::copy(data.c_str(), data.size());
  nb::gil_scoped_release release;
  return validate::validate_bytes(image.data(), image.size(), name).to_json().dump();
}

#if QBVH16_WITH_CUDA
// --- the CUDA runtime ----------------------------------------------------------------------
// Device arrays arrive as pointers, which the package's Python layer takes from their
// __cuda_array_interface__ or, through dlpack_rows, from DLPack; the trace is asynchronous on the
// given stream, as a CUDA library call is. Host arrays are copied in and out (synchronous).

// A DLPack device array of float32 rows: its pointer, rows and columns (its owner keeps it alive).
using DeviceRows = nb::ndarray<float, nb::ndim<2>, nb::c_contig, nb::device::cuda>;

nb::tuple dlpack_rows(DeviceRows a) { return nb::make_tuple(uintptr_t(a.data()), a.shape(0), a.shape(1)); }

void trace_pointers(const cuda::DeviceScene& scene, uintptr_t rays, uintptr_t hits, uint64_t count, bool any_hit,
                    uintptr_t stream) {
  nb::gil_scoped_release release;
  scene.trace(reinterpret_cast<const Ray*>(rays), reinterpret_cast<Hit*>(hits), count, any_hit,
              reinterpret_cast<cudaStream_t>(stream));
}

void trace_instances_pointers(const cuda::DeviceScene& scene, uintptr_t rays, uintptr_t hits, uint64_t count,
                              bool any_hit, uintptr_t stream) {
  nb::gil_scoped_release release;
  scene.trace_instances(reinterpret_cast<const Ray*>(rays), reinterpret_cast<InstanceHit*>(hits), count, any_hit,
                        reinterpret_cast<cudaStream_t>(stream));
}

// Host rays and hits (H: Hit or InstanceHit) through the GPU: copied in, traced, copied out.
template <class H, class Rows>
void trace_host(const cuda::DeviceScene& scene, RayRows rays, Rows hits, bool any_hit) {
  if (rays.shape(0) != hits.shape(0)) throw nb::value_error("trace: the hit array has another length than the rays");
  const uint64_t n = rays.shape(0);
  if (n == 0) return;
  nb::gil_scoped_release release;
  const std::vector<Ray> host(reinterpret_cast<const Ray*>(rays.data()), reinterpret_cast<const Ray*>(rays.data()) + n);
  std::vector<H> out;
  if constexpr (std::is_same_v<H, InstanceHit>)
    out = scene.trace_instances(host, any_hit);
  else
    out = scene.trace(host, any_hit);
  std::memcpy(hits.data(), out.data(), n * sizeof(H));
}

// A device array of n hits, (n, 4) float32 as DLPack sees it (the fourth column holds prim's
// bits; an instanced scene's, columns = 5, the fifth the instance's), freed when its last user
// lets go.
nb::ndarray<nb::array_api, float, nb::ndim<2>, nb::device::cuda> device_hits(uint64_t n, size_t columns) {
  if (columns != 4 && columns != 5) throw nb::value_error("device_hits: 4 or 5 columns");
  void* memory = nullptr;
  cuda::check(cudaMalloc(&memory, std::max<uint64_t>(1, n) * columns * sizeof(float)), "cudaMalloc (hits)");
  nb::capsule owner(memory, [](void* p) noexcept { cudaFree(p); });
  int device = 0;
  cuda::check(cudaGetDevice(&device), "cudaGetDevice");
  return nb::ndarray<nb::array_api, float, nb::ndim<2>, nb::device::cuda>(static_cast<float*>(memory), {size_t(n), columns}, owner,
                                                                  {}, nb::dtype<float>(), nb::device::cuda::value,
                                                                  device);
}
#endif

}  // namespace
}  // namespace qbvh16::python

NB_MODULE(_core, m) {
  using namespace qbvh16;
  using namespace qbvh16::python;
  m.doc() = "qbvh16's compiler, CPU runtime and validator (the public interface is the qbvh16 package)";

  g_error = PyErr_NewExceptionWithDoc("qbvh16.Error", "Base of the errors qbvh16 raises.", PyExc_RuntimeError, nullptr);
  g_load_error = PyErr_NewExceptionWithDoc("qbvh16.LoadError", "A .qbvh16 file that cannot be used; the message names it.",
                                           g_error, nullptr);
  g_compile_error = PyErr_NewExceptionWithDoc(
      "qbvh16.CompileError", "A mesh that cannot be read or compiled (a format limit passed); the message names it.",
      g_error, nullptr);
  g_write_error = PyErr_NewExceptionWithDoc("qbvh16.WriteError", "An output file that cannot be written.", g_error,
                                            nullptr);
  g_cuda_error = PyErr_NewExceptionWithDoc("qbvh16.CudaError", "A CUDA call that failed.", g_error, nullptr);
  m.attr("Error") = nb::handle(g_error);
  m.attr("LoadError") = nb::handle(g_load_error);
  m.attr("CompileError") = nb::handle(g_compile_error);
  m.attr("WriteError") = nb::handle(g_write_error);
  m.attr("CudaError") = nb::handle(g_cuda_error);
  nb::register_exception_translator(translate);

  m.attr("FORMAT_VERSION") = std::to_string(kVersionMajor) + "." + std::to_string(kVersionMinor);
  m.attr("INVALID_ID") = kInvalidId;
#if QBVH16_WITH_CUDA
  m.attr("HAVE_CUDA") = true;
#else
  m.attr("HAVE_CUDA") = false;
#endif

  m.def("compile_files", &compile_files, "inputs"_a, "options"_a, "output"_a.none());
  m.def("compile_arrays", &compile_arrays, "positions"_a, "face_indices"_a, "face_sizes"_a.none(),
        "materials"_a.none(), "options"_a, "output"_a.none(), "name"_a);
  m.def("validate_file", &validate_file, "path"_a, "source"_a.none(), "leak_rays"_a, "resource_roots"_a);
  m.def("validate_bytes", &validate_bytes, "data"_a, "name"_a);
  m.def("link", &link_objects, "objects"_a, "instance_objects"_a, "transforms"_a, "user_ids"_a, "threads"_a,
        "output"_a.none(), "names"_a.none());

  nb::class_<Scene>(m, "Scene")
      .def_static(
          "load",
          [](const std::string& path) {
            nb::gil_scoped_release release;
            return Scene::load(path);
          },
          "path"_a)
      .def_static(
          "from_bytes",
          [](const nb::bytes& data, const std::string& name) { return Scene::from_bytes(data.c_str(), data.size(), name); },
          "data"_a, "name"_a)
      .def("info_json", [](const Scene& s, const std::string& file) { return tools::scene_info(s, file).dump(); },
           "file"_a)
      .def("trace", &trace, "rays"_a, "hits"_a, "any_hit"_a, "threads"_a)
      .def("trace_instances", &trace_instances, "rays"_a, "hits"_a, "any_hit"_a, "threads"_a)
      .def("world_triangles", &world_triangles, "instances"_a, "ids"_a)
      .def("instance_materials", &instance_materials, "instances"_a, "ids"_a)
      .def("instance_records", &instance_records)
      .def_prop_ro("instanced", &Scene::instanced)
      .def_prop_ro("instance_count", &Scene::instance_count)
      .def_prop_ro("object_count", &Scene::object_count)
      .def("triangles", &triangles, "ids"_a)
      .def("rays", &make_ray_set, "kind"_a, "width"_a, "height"_a, "count"_a, "seed"_a)
      .def("materials", [](const Scene& s, Ids ids) { return per_id(s, ids, false); }, "ids"_a)
      .def("source_triangles", [](const Scene& s, Ids ids) { return per_id(s, ids, true); }, "ids"_a)
      .def_prop_ro("id_count", &Scene::id_count)
      .def_prop_ro("triangle_count", [](const Scene& s) { return s.header().triangle_count; })
      .def_prop_ro("file_size", &Scene::file_size)
      .def_prop_ro("memory_bytes", &Scene::memory_bytes)
      .def_prop_ro("bounds", [](const Scene& s) {
        const FileHeader& h = s.header();
        return nb::make_tuple(nb::make_tuple(h.scene_min[0], h.scene_min[1], h.scene_min[2]),
                              nb::make_tuple(h.scene_max[0], h.scene_max[1], h.scene_max[2]));
      });

#if QBVH16_WITH_CUDA
  nb::class_<cuda::DeviceScene>(m, "DeviceScene")
      .def_static(
          "load",
          [](const std::string& path) {
            nb::gil_scoped_release release;
            return cuda::DeviceScene::load(path);
          },
          "path"_a)
      .def_static("upload", &cuda::DeviceScene::upload, "scene"_a)
      .def("trace_pointers", &trace_pointers, "rays"_a, "hits"_a, "count"_a, "any_hit"_a, "stream"_a)
      .def("trace_host", &trace_host<Hit, HitRows>, "rays"_a, "hits"_a, "any_hit"_a)
      .def("trace_instances_pointers", &trace_instances_pointers, "rays"_a, "hits"_a, "count"_a, "any_hit"_a,
           "stream"_a)
      .def("trace_instances_host", &trace_host<InstanceHit, InstanceHitRows>, "rays"_a, "hits"_a, "any_hit"_a)
      .def_prop_ro("instanced", &cuda::DeviceScene::instanced)
      .def_prop_ro("device_bytes", &cuda::DeviceScene::device_bytes);
  m.def("device_hits", &device_hits, "count"_a, "columns"_a);
  m.def("dlpack_rows", &dlpack_rows, "array"_a);
#endif
}
