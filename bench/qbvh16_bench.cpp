// qbvh16_bench.cpp - one scene, measured: storage, build, trace speed, and Embree beside it.
//
//   qbvh16_bench MESH [--subdivide K] [--name NAME] --qbvh16 PATH/TO/qbvh16 --work DIR --out RESULT.json
//
// Each mode is compiled by the qbvh16 program in a child process, so that its peak memory
// (the child's maximum resident set, import included) is the build's own. The ray sets are made
// once, on the float-mode file (camera rays; diffuse bounces and shadow rays from their hits),
// and every mode and Embree trace exactly the same rays. A trace time is the median of
// --repeats runs. bench/run_bench.py runs this per scene and writes docs/results.md.
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "embree_peer.h"
#include "import/import.h"
#include "qbvh16/scene.h"
#include "rays.h"
#include "subdivide.h"

namespace qbvh16::bench {
namespace {

struct Options {
  std::string mesh, name, qbvh16, work = ".", out;
  unsigned subdivide = 0;
  int width = 1024, height = 768;
  uint64_t rays = 1000000;
  int repeats = 5;
  std::vector<unsigned> threads = {1, 2};
  bool embree = true;
};

struct ChildRun {
  std::string out;
  double seconds = 0;
  double peak_rss_mb = 0;
};

// Runs argv, capturing stdout; its peak resident set from wait4. Throws on failure.
ChildRun run_child(const std::vector<std::string>& argv) {
  int pipefd[2];
  if (pipe(pipefd) != 0) throw std::runtime_error("pipe failed");
  const auto t0 = std::chrono::steady_clock::now();
  const pid_t pid = fork();
  if (pid == 0) {
    dup2(pipefd[1], STDOUT_FILENO);
    close(pipefd[0]);
    close(pipefd[1]);
    std::vector<char*> args;
    for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    execv(args[0], args.data());
    _exit(127);
  }
  close(pipefd[1]);
  ChildRun r;
  char buf[4096];
  ssize_t n;
  while ((n = read(pipefd[0], buf, sizeof buf)) > 0) r.out.append(buf, size_t(n));
  close(pipefd[0]);
  int status = 0;
  struct rusage usage {};
  wait4(pid, &status, 0, &usage);
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  r.peak_rss_mb = double(usage.ru_maxrss) / 1024.0;  // Linux reports kilobytes
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    std::string cmd;
    for (const std::string& a : argv) cmd += a + " ";
    throw std::runtime_error("failed: " + cmd);
  }
  return r;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// Median seconds of `repeats` runs of f().
template <class F>
double time_median(int repeats, F f) {
  std::vector<double> s;
  for (int i = 0; i < repeats; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    f();
    s.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  return median(s);
}

struct RaySet {
  std::string kind;
  std::vector<Ray> rays;
  bool any_hit;
};

struct ModeConfig {
  const char* name;  // the result's "mode"
  const char* mode;  // --mode
  uint32_t leaf_size;
  std::vector<std::string> extra;  // further compile options
};
// "watertight": on node pairs (format 1.2); "wide": on wide nodes (format 1.3, the default of
// `qbvh16 compile`), with the compiler's default leaf size; "clusters": the same tree with
// clustered leaves (format 1.4).
const ModeConfig kModes[] = {{"float", "float", 4, {}},
                             {"paper", "paper", 16, {}},
                             {"watertight", "watertight", 16, {"--nodes", "pairs"}},
                             {"wide", "watertight", 6, {"--nodes", "wide"}},
                             {"clusters", "watertight", 6, {"--nodes", "wide", "--leaves", "clusters"}}};

uint64_t count_hits(const std::vector<Hit>& hits) {
  uint64_t n = 0;
  for (const Hit& h : hits) n += h.prim != kInvalidId;
  return n;
}

std::string cpu_name() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("model name", 0) == 0) return line.substr(line.find(':') + 2);
  return "unknown";
}

nlohmann::json run(const Options& o) {
  compiler::SourceMesh mesh = compiler::import_mesh(o.mesh);
  if (o.subdivide) compiler::subdivide(mesh, o.subdivide);
  nlohmann::json result;
  result["scene"] = o.name;
  result["source"] = o.mesh;
  result["subdivide"] = o.subdivide;
  result["triangles"] = mesh.triangles.size();
  result["machine"] = {{"cpu", cpu_name()}, {"hardware_threads", std::thread::hardware_concurrency()},
                       {"compiler", std::string("g++ ") + __VERSION__}};
  const unsigned build_threads = *std::max_element(o.threads.begin(), o.threads.end());

  // Compile every mode in a child process.
  std::vector<Scene> scenes;
  nlohmann::json modes = nlohmann::json::array();
  for (const ModeConfig& m : kModes) {
    const std::string file = o.work + "/" + o.name + "." + m.name + ".qbvh16";
    std::vector<std::string> argv = {o.qbvh16, "-q", "compile", o.mesh, "-o", file, "--mode", m.mode, "--leaf-size",
                                     std::to_string(m.leaf_size), "--subdivide", std::to_string(o.subdivide),
                                     "--threads", std::to_string(build_threads), "--json"};
    argv.insert(argv.end(), m.extra.begin(), m.extra.end());
    const ChildRun c = run_child(argv);
    nlohmann::json stats = nlohmann::json::parse(c.out);
    stats["mode"] = m.name;
    // The compile's own peak: the child's rusage also counts this process's pages, which the
    // child shared until its exec (so later modes looked larger by the scenes loaded before).
    stats["peak_rss_mb"] =
        stats.contains("peak_resident_bytes") ? stats["peak_resident_bytes"].get<double>() / 1048576.0 : c.peak_rss_mb;
    stats["wall_seconds"] = c.seconds;
    modes.push_back(stats);
    scenes.push_back(Scene::load(file));
  }

  // The ray sets, from the float file.
  const Scene& reference = scenes[0];
  const FileHeader& h = reference.header();
  std::vector<RaySet> sets;
  sets.push_back({"camera", tools::camera_rays(tools::auto_camera(h.scene_min, h.scene_max), o.width, o.height), false});
  sets.push_back({"shadow", tools::shadow_rays(reference, o.width, o.height, o.rays, 7), true});
  sets.push_back({"diffuse", tools::diffuse_rays(reference, o.width, o.height, o.rays, 7), false});
  nlohmann::json ray_info = nlohmann::json::object();
  for (const RaySet& s : sets) ray_info[s.kind] = s.rays.size();
  result["rays"] = ray_info;

  for (size_t i = 0; i < scenes.size(); ++i) {
    nlohmann::json speed = nlohmann::json::object();
    for (const RaySet& s : sets) {
      std::vector<Hit> hits(s.rays.size());
      nlohmann::json per_threads = nlohmann::json::object();
      for (unsigned t : o.threads) {
        const double sec = time_median(o.repeats, [&] { scenes[i].trace(s.rays.data(), hits.data(), s.rays.size(), s.any_hit, t); });
        per_threads[std::to_string(t)] = double(s.rays.size()) / sec * 1e-6;
      }
      speed[s.kind] = {{"mrays", per_threads}, {"hits", count_hits(hits)}};
    }
    modes[i]["speed"] = speed;
    // What the CPU runtime holds while it traces (Scene::memory_bytes).
    modes[i]["runtime_bytes"] = scenes[i].memory_bytes();
    modes[i]["runtime_bytes_per_triangle"] =
        double(scenes[i].memory_bytes()) / double(scenes[i].header().triangle_count);
  }
  result["modes"] = modes;

  if (o.embree) {
    nlohmann::json peers = nlohmann::json::array();
    for (EmbreeConfig config : {EmbreeConfig::High, EmbreeConfig::Compact}) {
      EmbreeScene e(mesh, config, build_threads);
      nlohmann::json p;
      p["config"] = embree_config_name(config);
      p["version"] = EmbreeScene::version();
      p["build_seconds"] = e.build().build_seconds;
      p["bytes_with_buffers"] = e.build().bytes_with_buffers;
      p["buffer_bytes"] = e.build().buffer_bytes;
      const double tris = double(mesh.triangles.size());
      p["bytes_per_triangle_with_buffers"] = double(e.build().bytes_with_buffers) / tris;
      p["bytes_per_triangle"] = double(e.build().bytes_with_buffers - e.build().buffer_bytes) / tris;
      nlohmann::json speed = nlohmann::json::object();
      for (const RaySet& s : sets) {
        std::vector<Hit> hits(s.rays.size());
        nlohmann::json packets = nlohmann::json::object();
        for (int packet : {1, 8}) {
          nlohmann::json per_threads = nlohmann::json::object();
          for (unsigned t : o.threads) {
            const double sec = time_median(o.repeats, [&] { e.trace(s.rays.data(), hits.data(), s.rays.size(), s.any_hit, packet, t); });
            per_threads[std::to_string(t)] = double(s.rays.size()) / sec * 1e-6;
          }
          packets[packet == 1 ? "intersect1" : "intersect8"] = per_threads;
        }
        speed[s.kind] = {{"mrays", packets}, {"hits", count_hits(hits)}};
      }
      p["speed"] = speed;
      peers.push_back(p);
    }
    result["embree"] = peers;
  }
  return result;
}

}  // namespace
}  // namespace qbvh16::bench

int main(int argc, char** argv) {
  using namespace qbvh16::bench;
  Options o;
  CLI::App app{"Benchmark one scene: qbvh16's modes and Embree 3 on the same rays"};
  app.add_option("mesh", o.mesh, "Mesh file (any format qbvh16 compile reads)")->required();
  app.add_option("--name", o.name, "Scene name in the results (default: the file's stem)");
  app.add_option("--subdivide", o.subdivide, "Midpoint subdivision levels applied after import (larger scenes)");
  app.add_option("--qbvh16", o.qbvh16, "The qbvh16 program")->required();
  app.add_option("--work", o.work, "Folder for the compiled files");
  app.add_option("--out", o.out, "Result JSON (default: stdout)");
  app.add_option("--width", o.width, "Camera image width");
  app.add_option("--height", o.height, "Camera image height");
  app.add_option("--rays", o.rays, "Diffuse and shadow rays");
  app.add_option("--repeats", o.repeats, "Timed runs per measurement (the median is kept)")->check(CLI::PositiveNumber);
  app.add_option("--threads", o.threads, "Thread counts to trace with")->delimiter(',');
  app.add_flag("!--no-embree", o.embree, "Skip the Embree peer");
  CLI11_PARSE(app, argc, argv);
  if (o.name.empty()) {
    o.name = o.mesh.substr(o.mesh.find_last_of('/') + 1);
    o.name = o.name.substr(0, o.name.find('.'));
    if (o.subdivide) o.name += "-s" + std::to_string(o.subdivide);
  }
  try {
    const nlohmann::json j = run(o);
    if (o.out.empty()) {
      std::cout << j.dump(2) << std::endl;
    } else {
      std::ofstream(o.out) << j.dump(2) << std::endl;
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "qbvh16_bench: %s\n", e.what());
    return 2;
  }
  return 0;
}
