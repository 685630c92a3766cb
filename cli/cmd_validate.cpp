// cmd_validate.cpp - `qbvh16 validate FILE [--json]`: exit 0 valid, 1 invalid, 2 unusable.
#include <cstdio>
#include <iostream>

#include "commands.h"
#include "validate.h"

namespace qbvh16::cli {

Command add_validate(CLI::App& app, const GlobalOptions& global) {
  struct Args {
    std::string file, source;
    bool json = false;
  };
  auto args = std::make_shared<Args>();
  app.add_option("file", args->file, ".qbvh16 file to check")->required();
  app.add_option("--source", args->source, "Source mesh, for crack measurement (not available yet in 1.0)");
  app.add_flag("--json", args->json, "One JSON object on stdout: valid, failures, what was checked");
  return [args, &global] {
    if (!args->source.empty()) {
      std::fprintf(stderr, "qbvh16 validate: --source (crack measurement) is not implemented in this version\n");
      return 2;
    }
    const validate::Report r = validate::validate_file(args->file);
    if (args->json) {
      std::cout << r.to_json().dump(2) << std::endl;
    } else {
      for (const std::string& f : r.failures) std::fprintf(stderr, "%s: %s\n", args->file.c_str(), f.c_str());
      if (!global.quiet) {
        if (r.valid())
          std::printf("%s: valid (%llu boxes and %llu vertices checked, %llu primitives reached)\n", args->file.c_str(),
                      (unsigned long long)r.boxes_checked, (unsigned long long)r.vertices_checked,
                      (unsigned long long)r.primitives_reached);
        else
          std::printf("%s: %s (%zu failures)\n", args->file.c_str(), r.usable ? "INVALID" : "UNUSABLE", r.failures.size());
      }
    }
    return r.exit_code();
  };
}

}  // namespace qbvh16::cli
