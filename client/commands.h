// Subcommands of the fracrecon CLI. Each Add*Command registers its options
// and a callback on `app`; the callback sets `exit_code` (0 ok, 1 data error,
// 2 usage error) so main can return it.
#pragma once

#include <CLI/CLI.hpp>

namespace fracrecon::cli {

struct CommandContext {
  int exit_code = 0;
};

void AddInspectCommand(CLI::App& app, CommandContext& context);   // cmd_inspect.cc
void AddPhantomCommand(CLI::App& app, CommandContext& context);   // cmd_phantom.cc
void AddEvaluateCommand(CLI::App& app, CommandContext& context);  // cmd_evaluate.cc
void AddSegmentCommand(CLI::App& app, CommandContext& context);   // cmd_segment.cc
void AddClassifyCommand(CLI::App& app, CommandContext& context);  // cmd_classify.cc
void AddReconstructCommand(CLI::App& app, CommandContext& context);  // cmd_reconstruct.cc
// submit, status, watch, list, cancel, fetch against fracrecond (cmd_remote.cc);
// only in builds with the server (FRACRECON_WITH_SERVER).
void AddRemoteCommands(CLI::App& app, CommandContext& context);

}  // namespace fracrecon::cli
