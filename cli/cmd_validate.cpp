// cmd_validate.cpp - `qbvh16 validate FILE [--source MESH [--leak-rays N]] [--json]`:
// exit 0 valid, 1 invalid, 2 unusable (the file, or the source mesh).
#include <cstdio>
#include <iostream>
#include <optional>

#include "commands.h"
#include "io.h"
#include "import/import.h"
#include "validate.h"

namespace qbvh16::cli {
namespace {

void print_cracks(const std::string& file, const validate::CrackReport& c) {
  std::printf("%s: cracks: %llu of %llu shared vertices have gaps (max gap %.3g, %.3g of the diagonal); "
              "%llu of %llu rays leak\n",
              file.c_str(), (unsigned long long)c.gaps, (unsigned long long)c.shared_vertices, c.max_gap,
              c.max_gap_relative, (unsigned long long)c.leaks, (unsigned long long)c.rays_tested);
}

}  // namespace

Command add_validate(CLI::App& app, const GlobalOptions& global) {
  struct Args {
    std::string file, source;
    uint64_t leak_rays = validate::CrackOptions{}.leak_rays;
    bool json = false;
    std::vector<std::string> resource_roots;
  };
  auto args = std::make_shared<Args>();
  app.add_option("file", args->file, ".qbvh16 file to check (- for stdin)")->required();
  app.add_option("--source", args->source,
                 "The mesh the file was compiled from: also measure cracks (gaps at shared vertices, leaking rays)");
  app.add_option("--leak-rays", args->leak_rays, "With --source: rays aimed at shared edges and vertices")
      ->capture_default_str();
  app.add_option("--resource-root", args->resource_roots,
                 "With --source: a folder (besides the source's own) from which it may read the files it names")
      ->type_name("DIR");
  app.add_flag("--json", args->json, "One JSON object on stdout: valid, failures, what was checked, cracks");
  return [args, &global] {
    std::optional<validate::SourceGeometry> source;
    if (!args->source.empty()) {
      try {
        compiler::ImportOptions import_options;
        import_options.resource_roots = args->resource_roots;
        compiler::SourceMesh mesh = compiler::import_mesh(args->source, import_options);
        source = validate::SourceGeometry{std::move(mesh.positions), std::move(mesh.triangles)};
      } catch (const compiler::ImportError& e) {
        std::fprintf(stderr, "qbvh16 validate: %s\n", e.what());  // what() names the file
        return 2;
      }
    }
    validate::CrackOptions options;
    options.leak_rays = args->leak_rays;
    validate::Report r;
    if (args->file == "-") {  // the validator reads files; standard input is copied in first
      const std::vector<uint8_t> bytes = read_input("-");
      const FileBuffer image = FileBuffer::copy(bytes.data(), bytes.size());
      r = source ? validate::validate_bytes(image.data(), image.size(), "<stdin>", *source, options)
                 : validate::validate_bytes(image.data(), image.size(), "<stdin>");
    } else {
      r = source ? validate::validate_file(args->file, *source, options) : validate::validate_file(args->file);
    }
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
        if (r.cracks) print_cracks(args->file, *r.cracks);
      }
    }
    return r.exit_code();
  };
}

}  // namespace qbvh16::cli
