// The subcommands of the `magist3r` binary. Each lives in its own cmd_*.cc
// and adds itself to the CLI11 app; main.cc calls every Add*Command.
#pragma once

namespace CLI {
class App;
}

namespace magist3r::cli {

void AddInfoCommand(CLI::App& app);
void AddVggtCommand(CLI::App& app);
void AddSaladCommand(CLI::App& app);
void AddVggtOmegaCommand(CLI::App& app);
void AddMagmaCommand(CLI::App& app);
void AddTrainMagmaCommand(CLI::App& app);
void AddVocabularyCommand(CLI::App& app);
void AddEvalCommand(CLI::App& app);
void AddSimulateCommand(CLI::App& app);
void AddRunCommand(CLI::App& app);
void AddDemoCommand(CLI::App& app);
void AddServerCommand(CLI::App& app);
void AddAgentCommand(CLI::App& app);
void AddViewCommand(CLI::App& app);
void AddStatusCommand(CLI::App& app);
void AddParityCommand(CLI::App& app);
void AddFrontendBenchCommand(CLI::App& app);

}  // namespace magist3r::cli
