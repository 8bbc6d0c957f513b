// The dataset readers behind OpenDataset (io/dataset.h), callable directly.
// Each throws magist3r::Error naming the file or folder and the problem.
//
// "replica" / "aria" (ReplicaMultiagent / AriaMultiagent):
//   SCENE/<agent>/results/frame%06d.jpg, depth%06d.png (16-bit, metres =
//   value / 6553.5), SCENE/<agent>/traj.txt (one camera-to-world 4x4 per line,
//   16 numbers row-major, OpenCV axes; the first NumFrames poses are used),
//   optional SCENE/<agent>/timestamps.txt (one time in seconds per line).
//   Agents are the sorted subfolders that contain results/ (SCENE itself when
//   it contains results/). Without depth PNGs the agent has no depth; without
//   traj.txt no ground truth. camera.json (io/camera_json.h) in the agent
//   folder, else in SCENE, overrides the defaults: Replica 1200x680 fx=fy=600
//   cx=599.5 cy=339.5; Aria 512x512 fx=fy=280 cx=cy=255.5. `format` "auto"
//   picks Aria when the first frame is 512x512.
// "tum" (TUM RGB-D): rgb.txt, optional depth.txt and groundtruth.txt
//   (timestamp tx ty tz qx qy qz qw). Each RGB frame is paired with the nearest
//   depth frame (dropped when none is within tum_max_time_difference) and the
//   nearest ground-truth pose within that tolerance (none: no pose for the
//   frame). Depth = value / 5000. Default camera fr1 (517.3 516.5 318.6 255.3,
//   640x480), overridden by camera.json in the folder. One agent named after
//   the folder.
// "scannet" (ScanNet's SensReader export; ScanNet++ and others exported the
//   same way): SCENE/color/<n>.jpg, SCENE/depth/<n>.png (16-bit millimetres),
//   SCENE/pose/<n>.txt (camera-to-world 4x4; -inf entries: no pose for that
//   frame, no ground truth), SCENE/intrinsic/intrinsic_color.txt and
//   intrinsic_depth.txt (4x4, fx 0 cx / 0 fy cy). The agent's camera is the
//   depth camera at the depth maps' size; colour frames of another size or
//   intrinsics (ScanNet: 1296x968 against 640x480) are resampled into it
//   (registered sensors: one centre and orientation). Frames are the numbered
//   colour images; each needs its depth map and pose file. Timestamps n / fps.
//   One agent named after the folder. Auto-detected by the four folders.
// "scannetpp" (ScanNet++ iPhone data, frames extracted by the ScanNet++
//   toolkit's prepare_iphone_data): SCENE/iphone/ (or that folder itself)
//   with rgb/frame_%06d.jpg, depth/frame_%06d.png (16-bit millimetres, 256 x
//   192; optional) and pose_intrinsic_imu.json: per frame name "intrinsic"
//   (3x3 at the colour size), "aligned_pose" (camera-to-world 4x4 in the
//   laser scan's frame, OpenCV axes, as the toolkit back-projects with it;
//   "pose" when there is no aligned one), "timestamp" (seconds). As for
//   "scannet", the agent's camera is the depth camera (the intrinsic scaled
//   by depth width / colour width, as the toolkit scales it) and the colour
//   frames are resampled into it. A frame without an entry has no ground
//   truth. One agent named after the scene folder. Auto-detected by
//   pose_intrinsic_imu.json.
// "ase" (Aria Synthetic Environments): SCENE/rgb/vignette%07d.jpg (704 or
//   1408 px square, Aria's fisheye RGB camera), optional
//   SCENE/depth/depth%07d.png (16-bit millimetres along the ray from the
//   camera centre) and SCENE/trajectory.csv (a header, then per frame
//   graph_uid, tracking_timestamp_us, utc_timestamp_ns, tx ty tz, qx qy qz qw
//   of world_from_device). The calibration is the dataset's one
//   (projectaria_tools' getAseRgbCalibration: Fisheye624 and the RGB
//   camera's pose on the device). Frames are rectified into an upright
//   pinhole camera of ase_size x ase_size (default 512, the fisheye's focal
//   length at 512; the image turned 90 degrees clockwise as the ASE tutorial
//   shows it): colour bilinear, depth nearest and converted to z-depth;
//   outside the fisheye's valid radius black and no depth. One agent named
//   after the scene folder. Auto-detected by rgb/ and trajectory.csv.
// "images": the .jpg/.jpeg/.png files of a folder sorted by name, one agent
//   named after the folder; camera.json in the folder, else a centred camera
//   with default_hfov_deg; timestamps index / fps.
// "video": one video file (one agent named after the file stem), or a folder of
//   video files (one agent each, sorted by name). Decoded with OpenCV's FFmpeg
//   back end; the frames are counted by decoding the whole video once at open,
//   so NumFrames() is what actually decodes even when the container claims
//   more (then the last decoded frame is dropped as well: FFmpeg turns a cut
//   last packet into a partly grey frame without an error). Reading is
//   sequential (reading backwards reopens the file). camera.json beside the
//   video, else default_hfov_deg. Timestamps use
//   the container's frame rate (DatasetOptions::fps when it reports none).
// The stride of DatasetOptions applies to every format (timestamps keep the
// source frame's time).
#pragma once

#include <filesystem>
#include <memory>
#include <string>

#include "magist3r/geometry/fisheye624.h"
#include "magist3r/io/dataset.h"

namespace magist3r {

// `format`: "replica", "aria" or "auto".
std::unique_ptr<Dataset> OpenReplicaDataset(const std::string& scene, const std::string& format,
                                            const DatasetOptions& options);
std::unique_ptr<Dataset> OpenTumDataset(const std::string& folder, const DatasetOptions& options);
std::unique_ptr<Dataset> OpenScanNetDataset(const std::string& scene, const DatasetOptions& options);
std::unique_ptr<Dataset> OpenScanNetPPDataset(const std::string& scene, const DatasetOptions& options);
std::unique_ptr<Dataset> OpenAseDataset(const std::string& scene, const DatasetOptions& options);

// The ASE calibration (for the reader and the fixtures of the tests): the
// RGB fisheye at 704 or 1408 px, its valid radius, the camera's pose on the
// device, the rectified pinhole camera of `size` px, and the upright
// camera's pose in the fisheye camera's frame (a 90-degree turn).
Fisheye624 AseRgbFisheye(int image_size);
double AseRgbValidRadius(int image_size);
Rigid3d AseDeviceFromRgbCamera();
PinholeCamera AseRectifiedCamera(int size);
Rigid3d AseFisheyeFromUpright();

std::unique_ptr<Dataset> OpenImageFolderDataset(const std::string& folder,
                                                const DatasetOptions& options);
std::unique_ptr<Dataset> OpenVideoDataset(const std::string& path, const DatasetOptions& options);

// True for the file extensions treated as videos (.mp4 .avi .mov .mkv .webm
// .m4v .mpg .mpeg .wmv .flv, any case).
bool HasVideoExtension(const std::string& path);
// True for .jpg, .jpeg and .png (any case).
bool HasImageExtension(const std::string& path);
// "frame000012.jpg" with prefix "frame" -> 12 ("12.jpg" with prefix "" -> 12);
// -1 if the name does not match or the number has more than 18 digits.
long long NumberedName(const std::filesystem::path& file, const std::string& prefix);

}  // namespace magist3r
