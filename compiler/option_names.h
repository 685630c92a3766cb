// option_names.h - the compiler's options by the names users write them in.
//
// The program's flags (`--mode watertight`, `--memory-limit 12G`) and the Python package's
// keyword arguments take the same words; both read them here, so a name means one thing and a
// wrong one gets the same message everywhere.
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>

#include <nlohmann/json.hpp>

#include "compile.h"

namespace qbvh16::compiler {

// A name that is none of an option's choices; what() names the option and lists them.
class OptionError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

Mode parse_mode(const std::string& name);                 // paper, watertight, float
NodeLayout parse_node_layout(const std::string& name);    // auto, pairs, wide
LeafLayout parse_leaf_layout(const std::string& name);    // quads, clusters
FramePolicy parse_frame_policy(const std::string& name);  // auto, always, never

// "12G", "1.5G", "800M", "4096": bytes, the suffixes K, M, G and T powers of 1024 (a trailing B
// or iB is allowed). `option` names the option in the message.
uint64_t parse_size(const std::string& text, const char* option);

// What `qbvh16 compile --json` prints of a compile: its statistics, the mode and the leaf size
// used (the program adds the input and output names and the peak memory).
nlohmann::json compile_report(const CompileStats& stats, const CompileOptions& options);

}  // namespace qbvh16::compiler
