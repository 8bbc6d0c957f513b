magist3r_library(store SOURCES map_store.cc DEPS magist3r_util SQLite::SQLite3)
magist3r_test(store_test SOURCES map_store_test.cc DEPS magist3r_store)
