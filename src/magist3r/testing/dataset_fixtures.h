// Tiny datasets in the layouts users have, written from any AgentSequence
// with depth and ground truth (our generator's scenes): what the readers of
// io/dataset_formats.h are tested on.
#pragma once

#include <string>

#include "magist3r/io/dataset.h"

namespace magist3r::testing {

// ScanNet++ iPhone layout under SCENE/iphone/: colour frames at the
// sequence's size, depth at `depth_width` (the toolkit's convention: the
// colour intrinsic scaled by depth_width / width), pose_intrinsic_imu.json
// with intrinsic, aligned_pose and timestamp. Frames 0, stride, 2 stride ...
void WriteScanNetPPScene(const AgentSequence& seq, const std::string& scene, int depth_width, int stride = 1);

// Aria Synthetic Environments layout: fisheye frames (704 px) made from the
// sequence's pinhole frames (the upright camera turned back, each fisheye
// pixel's ray looked up in the sequence's frame), depth as millimetres along
// the ray, trajectory.csv of world_from_device.
void WriteAseScene(const AgentSequence& seq, const std::string& scene, int stride = 1);

}  // namespace magist3r::testing
