#include "magist3r/loop/vocabulary_training.h"

#include <cmath>

#include "magist3r/frontend/resample.h"
#include "magist3r/util/check.h"
#include "magist3r/util/timer.h"

namespace magist3r {

void VocabularyTrainingOptions::Check() const {
  vocabulary.Check();
  orb.Check();
  dataset.Check();
  MAGIST3R_REQUIRE(frame_stride >= 1, "--frame-stride must be >= 1, got ", frame_stride);
  MAGIST3R_REQUIRE(width == 0 || width >= 32, "--width must be 0 (native) or >= 32, got ", width);
}

std::vector<OrbDescriptor> TrainingDescriptors(const RgbImage& image, const VocabularyTrainingOptions& options) {
  if (options.width > 0 && image.width != options.width) {
    const int h = std::max(1, static_cast<int>(std::lround(static_cast<double>(image.height) * options.width / image.width)));
    return ExtractOrb(ResizeRgbArea(image, options.width, h), options.orb).descriptors;
  }
  return ExtractOrb(image, options.orb).descriptors;
}

OrbVocabulary TrainVocabularyFromDatasets(const std::vector<std::string>& dataset_paths,
                                          const VocabularyTrainingOptions& options,
                                          VocabularyTrainingSummary* summary) {
  options.Check();
  MAGIST3R_REQUIRE(!dataset_paths.empty(), "--dataset: give at least one dataset to train the vocabulary on");
  VocabularyTrainingSummary s;
  std::vector<std::vector<OrbDescriptor>> images;
  Timer timer;
  for (const std::string& path : dataset_paths) {
    const auto dataset = OpenDataset(path, options.dataset);
    for (const auto& agent : dataset->agents)
      for (int f = 0; f < agent->NumFrames(); f += options.frame_stride) {
        images.push_back(TrainingDescriptors(agent->ReadRgb(f), options));
        s.num_descriptors += static_cast<long long>(images.back().size());
      }
  }
  s.num_images = static_cast<int>(images.size());
  s.extract_seconds = timer.Seconds();
  MAGIST3R_REQUIRE(s.num_descriptors > 0, "no ORB features in the ", s.num_images,
                   " training images of the given datasets");
  Timer train;
  OrbVocabulary voc = OrbVocabulary::Train(images, options.vocabulary);
  s.train_seconds = train.Seconds();
  if (summary != nullptr) *summary = s;
  return voc;
}

}  // namespace magist3r
