// cmd_link.cpp - `qbvh16 link`: an instanced scene (format 1.5) from compiled object files.
#include <cstdio>

#include "commands.h"
#include "link.h"
#include "qbvh16/atomic_file.h"

namespace qbvh16::cli {

Command add_link(CLI::App& app, const GlobalOptions& global) {
  struct Args {
    std::vector<std::string> inputs;
    std::string out;
    unsigned threads = 0;
  };
  auto args = std::make_shared<Args>();
  app.add_option("inputs", args->inputs,
                 "A scene description (.json: objects and instances), or .qbvh16 object files placed once each "
                 "where they are")
      ->required();
  app.add_option("-o,--output", args->out, "The instanced .qbvh16 scene")->required();
  app.add_option("--threads", args->threads, "Threads for the instance tree (0: all cores; same bytes)");
  return [args, &global] {
    using namespace qbvh16::compiler;
    SceneDescription scene;
    const bool description = args->inputs.size() == 1 && args->inputs[0].size() > 5 &&
                             args->inputs[0].compare(args->inputs[0].size() - 5, 5, ".json") == 0;
    if (description) {
      scene = read_scene_description(args->inputs[0]);
    } else {
      for (uint32_t k = 0; k < args->inputs.size(); ++k) {
        scene.object_paths.push_back(args->inputs[k]);
        LinkInstance identity;
        identity.object = k;
        identity.user_id = k;
        scene.instances.push_back(identity);
      }
    }
    std::vector<LinkObject> objects;
    for (const std::string& path : scene.object_paths) objects.push_back(object_file(path));
    // The metadata names the objects as the description does (or as the arguments do).
    for (size_t k = 0; k < scene.object_names.size(); ++k) objects[k].name = scene.object_names[k];
    LinkOptions options;
    options.threads = args->threads;
    AtomicFile out(args->out);
    const uint64_t size =
        link_scene(objects, scene.instances, options,
                   LinkSink{[&](const uint8_t* d, uint64_t n) { out.append(d, n); },
                            [&](uint64_t at, const uint8_t* d, uint64_t n) { out.patch(at, d, n); }, nullptr});
    out.commit();
    if (!global.quiet)
      std::fprintf(stderr, "%s: %zu objects, %zu instances, %llu bytes\n", args->out.c_str(), objects.size(),
                   scene.instances.size(), (unsigned long long)size);
    return 0;
  };
}

}  // namespace qbvh16::cli
