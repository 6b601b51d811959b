#include <cellrad/testing/files.h>

#include <fstream>
#include <sstream>
#include <unistd.h>

namespace cellrad::testing {

std::filesystem::path data(const std::string& rel) { return std::filesystem::path(CELLRAD_DATA_DIR) / rel; }

std::filesystem::path scratch() {
  static const auto dir = [] {
    auto d = std::filesystem::temp_directory_path() / ("cellrad_test_" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    return d;
  }();
  return dir;
}

std::filesystem::path scratch(const std::string& sub) {
  auto d = scratch() / sub;
  std::filesystem::create_directories(d);
  return d;
}

std::filesystem::path write_file(const std::string& name, const std::string& text) {
  const auto p = scratch() / name;
  std::ofstream(p) << text;
  return p;
}

std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace cellrad::testing
