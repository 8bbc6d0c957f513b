magist3r_library(util
  SOURCES check.cc logging.cc progress.cc thread_pool.cc timer.cc strings.cc
  DEPS Threads::Threads)
magist3r_test(util_test SOURCES util_test.cc DEPS magist3r_util)
