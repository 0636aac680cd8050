// libFuzzer target (T11): the reduced-model parameter file loader on arbitrary
// bytes (through a scratch file: the loader reads a path). Pass: a valid
// parameter set that passes ReducedModelParams::Validate(), or one
// std::runtime_error naming the file; no crash, no sanitizer report.
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <string>

#include "plant/model_file.h"
#include "tests/fuzz/fuzz_target.h"

namespace {

struct Scratch {
  std::string path =
      (std::filesystem::temp_directory_path() / ("hrsg_fuzz_model_" + std::to_string(::getpid()) + ".toml")).string();
  ~Scratch() { std::remove(path.c_str()); }
};

const std::string& ScratchPath() {
  static const Scratch scratch;
  return scratch.path;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string& path = ScratchPath();
  {
    std::FILE* f = std::fopen(path.c_str(), "wb");
    HRSG_FUZZ_CHECK(f != nullptr, "scratch file can be written");
    const bool ok = std::fwrite(data, 1, size, f) == size;
    HRSG_FUZZ_CHECK(std::fclose(f) == 0 && ok, "scratch file written");
  }
  try {
    const hrsg::plant::ReducedModelParams p = hrsg::plant::LoadReducedModelParams(path);
    HRSG_FUZZ_CHECK(p.Validate().empty(), "a loaded parameter set is valid");
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    HRSG_FUZZ_CHECK(what.rfind(path, 0) == 0, what.c_str());
  }
  return 0;
}
