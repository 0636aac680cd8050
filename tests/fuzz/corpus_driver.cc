// The fuzz targets' main when they are not built by libFuzzer (GCC, or clang
// without HRSG_FUZZ): runs LLVMFuzzerTestOneInput once on every file of the
// folders or files named on the command line, so the seed corpus (and any
// crash reproducer added to it) is replayed as an ordinary CTest test.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "tests/fuzz/fuzz_target.h"
#include "tests/support/files.h"

int main(int argc, char** argv) {
  namespace fs = std::filesystem;
  std::vector<fs::path> files;
  for (int i = 1; i < argc; ++i) {
    const fs::path p(argv[i]);
    if (fs::is_directory(p)) {
      for (const auto& e : fs::recursive_directory_iterator(p))
        if (e.is_regular_file()) files.push_back(e.path());
    } else if (fs::is_regular_file(p)) {
      files.push_back(p);
    } else {
      std::fprintf(stderr, "corpus driver: %s: no such file or folder\n", argv[i]);
      return 2;
    }
  }
  std::sort(files.begin(), files.end());
  if (files.empty()) {
    std::fprintf(stderr, "corpus driver: no input files\n");
    return 2;
  }
  for (const auto& f : files) {
    const std::string bytes = hrsg::test_support::Slurp(f);
    LLVMFuzzerTestOneInput(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size());
  }
  std::printf("corpus driver: %zu inputs replayed, no failure\n", files.size());
  return 0;
}
