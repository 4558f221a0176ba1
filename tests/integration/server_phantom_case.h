// The small phantom case the service's end-to-end tests run a job on.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>

#include <gtest/gtest.h>

#include "engine/phantom/case_writer.h"
#include "engine/phantom/phantom.h"

namespace fracrecon::testing {

// Generates a PhantomSize::kSmall case (`seed`, `fragments`) and writes it to
// `dir` (fractured/, intact/, truth). nullopt, with the test failed, when
// either step fails; the case otherwise, for tests that compare with it.
inline std::optional<phantom::PhantomCase> WriteSmallPhantomCase(const std::filesystem::path& dir, uint64_t seed,
                                                                 int fragments) {
  phantom::PhantomOptions options;
  options.seed = seed;
  options.fragments = fragments;
  options.size = phantom::PhantomSize::kSmall;
  auto generated = phantom::GeneratePhantom(options);
  if (!generated.ok()) {
    ADD_FAILURE() << "phantom: " << generated.error().ToString();
    return std::nullopt;
  }
  auto written = phantom::WritePhantomCase(*generated, dir);
  if (!written.ok()) {
    ADD_FAILURE() << "phantom case " << dir << ": " << written.error().ToString();
    return std::nullopt;
  }
  return std::move(generated).value();
}

}  // namespace fracrecon::testing
