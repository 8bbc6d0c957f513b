// Training the ORB vocabulary from datasets (what `magist3r vocabulary`
// runs): ORB on every frame_stride-th frame of every agent of every dataset,
// resized to the width the point-map sources predict at (the features seen at
// run time), then OrbVocabulary::Train.
#pragma once

#include <string>
#include <vector>

#include "magist3r/io/dataset.h"
#include "magist3r/loop/orb_features.h"
#include "magist3r/loop/orb_vocabulary.h"

namespace magist3r {

struct VocabularyTrainingOptions {
  VocabularyOptions vocabulary;
  OrbOptions orb;
  // Every frame_stride-th frame of each agent is a training image (>= 1).
  int frame_stride = 5;
  // Images are resized to this width before ORB (0 = native); 518 is the
  // width of the simulated and vggt sources.
  int width = 518;
  // Dataset reader options (format, stride).
  DatasetOptions dataset;

  void Check() const;
};

struct VocabularyTrainingSummary {
  int num_images = 0;
  long long num_descriptors = 0;
  double extract_seconds = 0;
  double train_seconds = 0;
};

// Throws magist3r::Error naming the dataset for unreadable input, or if no
// image gave features.
OrbVocabulary TrainVocabularyFromDatasets(const std::vector<std::string>& dataset_paths,
                                          const VocabularyTrainingOptions& options,
                                          VocabularyTrainingSummary* summary = nullptr);

// ORB descriptors of one image, resized as the training does.
std::vector<OrbDescriptor> TrainingDescriptors(const RgbImage& image, const VocabularyTrainingOptions& options);

}  // namespace magist3r
