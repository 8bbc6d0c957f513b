magist3r_library(alignment
  SOURCES submap_aligner.cc overlap_aligner.cc ricp_aligner.cc depth_consistency.cc
  DEPS magist3r_frontend magist3r_geometry Open3D::Open3D)
magist3r_test(alignment_test SOURCES alignment_test.cc DEPS magist3r_alignment magist3r_testing)
