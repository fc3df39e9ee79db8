// Shared by the libFuzzer harnesses: readers that only take a path get the input through one
// temporary file per process (libFuzzer runs the inputs of a process one after the other).
#pragma once

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <string_view>

namespace mct::fuzz {

// A private folder /tmp/mct_fuzz_<pid>, removed at exit. Never destroyed itself: the exit
// handler runs after static destructors of objects constructed before its registration.
inline const std::string& TempDir() {
  static const std::string* dir = [] {
    auto* d = new std::string(
        (std::filesystem::temp_directory_path() / ("mct_fuzz_" + std::to_string(::getpid())))
            .string());
    std::filesystem::create_directories(*d);
    std::atexit([] {
      std::error_code ec;
      std::filesystem::remove_all(TempDir(), ec);
    });
    return d;
  }();
  return *dir;
}

// Writes `text` to TempDir()/name (replacing it) and returns the path.
inline std::string WriteTemp(const std::string& name, std::string_view text) {
  const std::string path = TempDir() + "/" + name;
  FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) std::abort();
  if (!text.empty() && std::fwrite(text.data(), 1, text.size(), f) != text.size()) std::abort();
  std::fclose(f);
  return path;
}

inline std::string_view Bytes(const uint8_t* data, size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

}  // namespace mct::fuzz
