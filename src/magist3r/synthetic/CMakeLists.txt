find_package(embree 3 REQUIRED)
magist3r_library(synthetic
  SOURCES floor_grid.cc scene.cc scene_palettes.cc scene_furniture.cc scene_shell.cc texture.cc renderer.cc
          trajectory.cc covisibility.cc simulate.cc
  DEPS magist3r_io magist3r_geometry magist3r_util embree opencv_core opencv_imgproc
       opencv_imgcodecs nlohmann_json::nlohmann_json)
magist3r_test(synthetic_test SOURCES synthetic_test.cc DEPS magist3r_synthetic)
magist3r_test(covisibility_test SOURCES covisibility_test.cc DEPS magist3r_synthetic)
