// tinygltf_impl.cpp - the one translation unit that compiles tinygltf's implementation.
//
// Why here and not Debian's libtinygltf.so: libdraco.so exports symbols of its own, older
// tinygltf copy, and mixing two implementations through the dynamic linker is asking for
// trouble; compiling the header's implementation into this static library pins the version we
// call.
//
// Why without TINYGLTF_ENABLE_DRACO: tinygltf 2.7's Draco path indexes bufferViews, buffers,
// accessors and decoded Draco attributes without range checks (a malformed file reads out of
// bounds or dereferences null) and ignores decode failures. import_gltf.cpp therefore decodes
// KHR_draco_mesh_compression itself with draco::Decoder after validating every reference.
//
// Why without stb_image: the compiler needs geometry only. Images are neither decoded nor
// read from disk (TINYGLTF_NO_EXTERNAL_IMAGE), and import_gltf.cpp installs a no-op image
// loader for embedded ones, so a missing or broken texture never fails an import.
#define TINYGLTF_IMPLEMENTATION
#include "tinygltf_config.h"
