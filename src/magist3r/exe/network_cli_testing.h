// What the network commands' CLI tests (vggt, salad, vggt-omega, magma) share:
// running one command in process, its error message, and the comparison of
// every out.<case>.<key> it wrote with the reference outputs. Header only,
// for tests.
#pragma once

#include <algorithm>
#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include <CLI/CLI.hpp>
#include <gtest/gtest.h>

#include "magist3r/io/safetensors.h"
#include "magist3r/util/check.h"

namespace magist3r::cli_testing {

using AddCommand = void (*)(CLI::App&);

inline void RunCli(AddCommand add, std::vector<std::string> args) {
  CLI::App app{"test"};
  app.require_subcommand(1);
  add(app);
  std::reverse(args.begin(), args.end());  // CLI11 takes the arguments reversed
  app.parse(args);
}

// The magist3r::Error the command throws ("" when it succeeds).
inline std::string ErrorOf(AddCommand add, std::vector<std::string> args) {
  try {
    RunCli(add, std::move(args));
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

// Every out.<case>.<key> of `got` in the reference's shape and within
// `tolerance` relative error (max abs error / max abs value) of `want`'s;
// returns how many tensors were compared.
inline int ExpectOutputsMatch(const SafetensorsFile& got, const SafetensorsFile& want,
                              const std::vector<std::string>& cases, const std::vector<std::string>& keys,
                              double tolerance = 1e-4) {
  int compared = 0;
  for (const std::string& c : cases) {
    for (const std::string& key : keys) {
      const std::string name = "out." + c + "." + key;
      const TensorView& w = want.Get(name);
      const auto gv = got.Get(name, w.shape).ToFloat(), wv = w.ToFloat();
      double err = 0, scale = 0;
      for (std::size_t i = 0; i < wv.size(); ++i) {
        err = std::max(err, std::abs(static_cast<double>(gv[i]) - wv[i]));
        scale = std::max(scale, std::abs(static_cast<double>(wv[i])));
      }
      EXPECT_LT(err / std::max(scale, 1e-30), tolerance) << name;
      ++compared;
    }
  }
  return compared;
}

}  // namespace magist3r::cli_testing
