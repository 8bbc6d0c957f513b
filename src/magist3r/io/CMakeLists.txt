if(MAGIST3R_NETWORKS_ONLY)
  # What the networks read: safetensors files (no OpenCV, no datasets).
  magist3r_library(io SOURCES safetensors.cc file_utils.cc DEPS magist3r_geometry nlohmann_json::nlohmann_json)
  return()
endif()
magist3r_library(io
  SOURCES
    camera_json.cc
    colmap_writer.cc
    dataset.cc
    file_sequence.cc
    file_utils.cc
    image_cv.cc
    image_io.cc
    ply.cc
    replica_dataset.cc
    scannet_dataset.cc
    scannetpp_dataset.cc
    ase_dataset.cc
    safetensors.cc
    trajectory.cc
    tum_dataset.cc
    image_folder_dataset.cc
    video_dataset.cc
  DEPS magist3r_geometry ${OpenCV_LIBS} nlohmann_json::nlohmann_json)
magist3r_test(io_test
  SOURCES
    image_io_test.cc
    writers_test.cc
    dataset_test.cc
    io_test_util.cc
  DEPS magist3r_io)
magist3r_test(safetensors_test SOURCES safetensors_test.cc DEPS magist3r_io)
# The ScanNet++ and ASE readers on scenes written from the test-support
# library's generated box room.
magist3r_test(dataset_formats_test SOURCES dataset_formats_test.cc io_test_util.cc DEPS magist3r_io magist3r_testing)
