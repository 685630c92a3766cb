// commands.h - the subcommands of the qbvh16 program, one file each (cmd_*.cpp).
//
// Each registers its options on the app and returns the exit code once run:
// 0 success, 1 a check failed (validate), 2 bad usage or input.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>

namespace qbvh16::cli {

struct GlobalOptions {
  bool quiet = false;
};

using Command = std::function<int()>;

Command add_compile(CLI::App& app, const GlobalOptions& global);
Command add_link(CLI::App& app, const GlobalOptions& global);
Command add_trace(CLI::App& app, const GlobalOptions& global);
Command add_rays(CLI::App& app, const GlobalOptions& global);
Command add_render(CLI::App& app, const GlobalOptions& global);
Command add_info(CLI::App& app, const GlobalOptions& global);
Command add_validate(CLI::App& app, const GlobalOptions& global);

}  // namespace qbvh16::cli
