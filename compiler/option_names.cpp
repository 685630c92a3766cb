// option_names.cpp - option names to values, and the compile report.
#include "option_names.h"

#include <cctype>
#include <cmath>
#include <initializer_list>
#include <utility>

namespace qbvh16::compiler {
namespace {

template <typename T>
T parse_choice(const std::string& name, const char* option, std::initializer_list<std::pair<const char*, T>> choices) {
  std::string list;
  for (const auto& [choice, value] : choices) {
    if (name == choice) return value;
    list += (list.empty() ? "" : ", ") + std::string(choice);
  }
  throw OptionError(std::string(option) + " '" + name + "' is not one of " + list);
}

}  // namespace

Mode parse_mode(const std::string& name) {
  return parse_choice<Mode>(name, "mode", {{"watertight", Mode::Watertight}, {"paper", Mode::Paper}, {"float", Mode::Float}});
}

NodeLayout parse_node_layout(const std::string& name) {
  return parse_choice<NodeLayout>(name, "nodes",
                                  {{"auto", NodeLayout::Auto}, {"wide", NodeLayout::Wide}, {"pairs", NodeLayout::Pairs}});
}

LeafLayout parse_leaf_layout(const std::string& name) {
  return parse_choice<LeafLayout>(name, "leaves", {{"quads", LeafLayout::Quads}, {"clusters", LeafLayout::Clusters}});
}

FramePolicy parse_frame_policy(const std::string& name) {
  return parse_choice<FramePolicy>(
      name, "frame", {{"auto", FramePolicy::Auto}, {"always", FramePolicy::Always}, {"never", FramePolicy::Never}});
}

uint64_t parse_size(const std::string& text, const char* option) {
  size_t used = 0;
  double value = -1;
  try {
    value = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  std::string suffix = text.substr(used);
  if (!suffix.empty() && (suffix.back() == 'B' || suffix.back() == 'b')) suffix.pop_back();
  if (suffix.size() > 1 && (suffix.back() == 'i')) suffix.pop_back();
  const std::string units = "KMGT";
  double scale = 1;
  if (suffix.size() == 1 && units.find(char(std::toupper(suffix[0]))) != std::string::npos)
    scale = std::ldexp(1.0, 10 * int(1 + units.find(char(std::toupper(suffix[0])))));
  else if (!suffix.empty())
    used = 0;
  const double bytes = value * scale;
  if (used == 0 || !(bytes >= 1) || bytes > 1e18)
    throw OptionError(std::string(option) + " '" + text +
                      "' is not a size: a positive number of bytes, or one with K, M, G or T (e.g. 12G)");
  return uint64_t(bytes);
}

nlohmann::json compile_report(const CompileStats& stats, const CompileOptions& options) {
  nlohmann::json j = stats.to_json();
  j["mode"] = mode_name(options.mode);
  j["leaf_size"] = options.effective_leaf_size();
  return j;
}

}  // namespace qbvh16::compiler
