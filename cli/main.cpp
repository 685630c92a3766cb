// main.cpp - `qbvh16 <command>`: git-style front end to the compiler, runtime and validator.
#include <cstdio>
#include <exception>
#include <vector>

#include "commands.h"

int main(int argc, char** argv) {
  using namespace qbvh16::cli;
  CLI::App app{"qbvh16: compressed BVH scenes for ray tracing meshes larger than GPU memory"};
  app.set_version_flag("--version", std::string("qbvh16 ") + QBVH16_VERSION);
  app.require_subcommand(1);
  GlobalOptions global;
  app.add_flag("-q,--quiet", global.quiet, "Print nothing but errors and requested data");

  std::vector<std::pair<CLI::App*, Command>> commands;
  auto add = [&](const char* name, const char* help, Command (*make)(CLI::App&, const GlobalOptions&)) {
    CLI::App* sub = app.add_subcommand(name, help);
    sub->fallthrough();  // global flags such as --quiet may follow the subcommand
    commands.emplace_back(sub, make(*sub, global));
  };
  add("compile", "Compile a mesh (OBJ, PLY, OFF, STL, glTF, GLB, DRC) into a .qbvh16 file", add_compile);
  add("link", "Place compiled .qbvh16 objects as instances in one two-level scene, without recompiling", add_link);
  add("validate", "Check a .qbvh16 file: integrity and box conservativeness", add_validate);
  add("info", "Describe a .qbvh16 file: header, sections, sizes", add_info);
  add("trace", "Trace rays from a .npy file, write hits to a .npy file", add_trace);
  add("rays", "Make a .npy ray file (camera or random rays) for a .qbvh16 scene", add_rays);
  add("render", "Render a .qbvh16 file to PNG or EXR with an automatic camera", add_render);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;  // --help and --version exit 0; usage errors are exit 2
  }
  for (auto& [sub, run] : commands) {
    if (!sub->parsed()) continue;
    try {
      return run();
    } catch (const std::exception& e) {
      std::fprintf(stderr, "qbvh16 %s: error: %s\n", sub->get_name().c_str(), e.what());
      return 2;
    }
  }
  return 2;
}
