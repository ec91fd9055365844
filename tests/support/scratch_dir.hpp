#pragma once
// A fresh folder for each test under the system's temporary directory, named
// after the running test (suite and name, '/' of parameterised tests made
// '_', plus the process id so that parallel ctest processes never share one),
// removed when the test ends. Files a test writes live there.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

namespace storesep::testing {

class ScratchDirTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::string name = std::string("storesep-") + info->test_suite_name() + "-" + info->name() +
                       "-" + std::to_string(::getpid());
    for (char& c : name) {
      if (c == '/') c = '_';
    }
    dir_ = std::filesystem::temp_directory_path() / name;
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  /// `name` inside the folder.
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  /// Writes `text` to `name` inside the folder; returns its path.
  std::string Write(const std::string& name, const std::string& text) const {
    std::ofstream(Path(name)) << text;
    return Path(name);
  }

  std::filesystem::path dir_;
};

}  // namespace storesep::testing
