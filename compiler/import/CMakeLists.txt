# qbvh16_import: reads OBJ/PLY/OFF/STL (OpenMesh), glTF/GLB (tinygltf + Draco) and .drc (Draco)
# into a welded SourceMesh. The parent (compiler/CMakeLists.txt) has already found OpenMesh,
# draco and nlohmann_json; the top level has found CGAL (polygon_triangulation.cpp only).

add_library(qbvh16_import STATIC
  import.cpp
  import_arrays.cpp
  weld.cpp
  import_openmesh.cpp
  import_obj.cpp
  external_resource.cpp
  mesh_file_checks.cpp
  polygon_triangulation.cpp
  import_draco.cpp
  draco_header.cpp
  import_gltf.cpp
  gltf_accessor.cpp
  tinygltf_impl.cpp
)
target_include_directories(qbvh16_import PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
# draco::draco is the shared library: draco_static duplicates symbols. We deliberately do NOT
# link TinyGLTF::TinyGLTF: Debian's libtinygltf.so is built without Draco and libdraco.so carries
# its own older tinygltf copy, so tinygltf_impl.cpp compiles the implementation we use.
target_link_libraries(qbvh16_import
  PRIVATE OpenMeshCore draco::draco nlohmann_json::nlohmann_json CGAL::CGAL)
