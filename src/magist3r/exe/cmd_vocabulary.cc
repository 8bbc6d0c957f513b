// `magist3r vocabulary`: trains the ORB bag-of-words vocabulary of the
// "bow-orb" global descriptor on datasets (generated scenes: see
// data/README.md for the command that made the shipped file).
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "magist3r/exe/commands.h"
#include "magist3r/loop/vocabulary_training.h"

namespace magist3r::cli {

void AddVocabularyCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("vocabulary", "Train the ORB bag-of-words vocabulary for loop detection");
  struct Args {
    std::vector<std::string> datasets;
    std::string out;
    VocabularyTrainingOptions options;
  };
  auto args = std::make_shared<Args>();
  cmd->add_option("--dataset", args->datasets, "Dataset folder to train on (repeat for several)")->required();
  cmd->add_option("--out", args->out, "Vocabulary file to write (e.g. data/orb_vocabulary.bin)")->required();
  cmd->add_option("--k", args->options.vocabulary.branching, "Branching factor of the tree")
      ->capture_default_str();
  cmd->add_option("--levels", args->options.vocabulary.levels, "Levels of the tree (at most k^levels words)")
      ->capture_default_str();
  cmd->add_option("--iterations", args->options.vocabulary.max_iterations, "k-majority iterations per node")
      ->capture_default_str();
  cmd->add_option("--seed", args->options.vocabulary.seed, "Seed of the clustering")->capture_default_str();
  cmd->add_option("--frame-stride", args->options.frame_stride, "Use every n-th frame of each agent")
      ->capture_default_str();
  cmd->add_option("--width", args->options.width, "Resize images to this width before ORB (0 = native)")
      ->capture_default_str();
  cmd->add_option("--max-features", args->options.orb.max_features, "ORB features per image")
      ->capture_default_str();
  cmd->add_option("--format", args->options.dataset.format, "Dataset layout (auto, replica, aria, tum, scannet, scannetpp, ase, images, video)")
      ->capture_default_str();
  cmd->callback([args] {
    VocabularyTrainingSummary s;
    const OrbVocabulary voc = TrainVocabularyFromDatasets(args->datasets, args->options, &s);
    const std::filesystem::path out(args->out);
    if (out.has_parent_path()) std::filesystem::create_directories(out.parent_path());
    voc.Save(args->out);
    std::printf("trained on %d images, %lld ORB descriptors (extraction %.1f s, clustering %.1f s)\n",
                s.num_images, s.num_descriptors, s.extract_seconds, s.train_seconds);
    std::printf("vocabulary: k=%d, levels=%d, %d words, %d nodes -> %s (%ju bytes)\n", voc.branching(),
                voc.levels(), voc.NumWords(), voc.NumNodes(), args->out.c_str(),
                static_cast<std::uintmax_t>(std::filesystem::file_size(out)));
  });
}

}  // namespace magist3r::cli
