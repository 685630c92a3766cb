// tinygltf_config.h - the one way this library includes tinygltf.
//
// tinygltf's inline code (e.g. the TinyGLTF constructor picking the default image callbacks)
// depends on these macros, so every translation unit must see the same ones as
// tinygltf_impl.cpp, or the program silently mixes two configurations. See tinygltf_impl.cpp
// for why each is set.
#pragma once

#define TINYGLTF_NO_STB_IMAGE
#define TINYGLTF_NO_STB_IMAGE_WRITE
#define TINYGLTF_NO_EXTERNAL_IMAGE
#include <tiny_gltf.h>
