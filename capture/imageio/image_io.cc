// Host side of the image I/O plugin (see image_io.h): lookup, dlopen + ABI check, and the
// cv::Mat <-> C table adaptation (the plugin copies decoded pixels into a cv::Mat we allocate).
#include "capture/imageio/image_io.h"

#include <dlfcn.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <memory>
#include <mutex>
#include <system_error>
#include <vector>

#include "capture/imageio/imageio_abi.h"
#include "core/base/input_file.h"

namespace mct::imageio {
namespace {

namespace fs = std::filesystem;

constexpr size_t kErrSize = 512;

int ToAbi(Pixel p) { return p == Pixel::kGray ? MCT_IMAGEIO_GRAY : MCT_IMAGEIO_BGR; }

unsigned char* AllocMat(void* ctx, int rows, int cols, int cv_type, size_t* step) {
  auto* m = static_cast<cv::Mat*>(ctx);
  m->create(rows, cols, cv_type);
  *step = m->step[0];
  return m->data;
}

// DecodeImageInto's allocation: the caller's buffer when the decoded image fits it exactly.
struct IntoTarget {
  cv::Mat* dst;
  int rows = 0, cols = 0;  // what the decoder asked for
};
unsigned char* AllocInto(void* ctx, int rows, int cols, int cv_type, size_t* step) {
  auto* t = static_cast<IntoTarget*>(ctx);
  t->rows = rows;
  t->cols = cols;
  if (rows != t->dst->rows || cols != t->dst->cols || cv_type != t->dst->type()) return nullptr;
  *step = t->dst->step[0];
  return t->dst->data;
}

// "no such file" / "permission denied" for a path the plugin could not read, else "".
std::string WhyUnreadable(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) return "no such file";
  if (fs::is_directory(path, ec)) return "is a directory";
  if (::access(path.c_str(), R_OK) != 0) return std::strerror(errno);
  return "";
}

// An image or video named by the user: readable, and a regular file within the size limit (a
// FIFO would block the decoder, /dev/zero never end).
Status CheckMediaFile(const std::string& path) {
  if (std::string why = WhyUnreadable(path); !why.empty()) return MakeError(path + ": " + why);
  return CheckInputFile(path, kMaxDataFileBytes);
}

}  // namespace

Result<const Plugin*> LoadImageIoPlugin(const std::string& path) {
  const std::string what = "image I/O plugin " + path + ": ";
  if (std::string why = WhyUnreadable(path); !why.empty()) return MakeError(what + why);
  // RTLD_LOCAL: the plugin's OpenCV codec libraries stay out of the global symbol scope.
  void* handle = ::dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (handle == nullptr) return MakeError(what + "cannot load: " + ::dlerror());
  auto entry = reinterpret_cast<MctImageioEntryPoint>(::dlsym(handle, MCT_IMAGEIO_ENTRY_POINT));
  if (entry == nullptr) {
    ::dlclose(handle);
    return MakeError(what + "no " MCT_IMAGEIO_ENTRY_POINT "() entry point: not an mctrack plugin");
  }
  const MctImageioPluginTable* table = entry();
  if (table == nullptr || table->abi_version != MCT_IMAGEIO_ABI_VERSION ||
      table->table_size < sizeof(MctImageioPluginTable)) {
    const unsigned got = table == nullptr ? 0u : table->abi_version;
    ::dlclose(handle);
    return MakeError(what + "ABI version " + std::to_string(got) + ", this program needs " +
                     std::to_string(MCT_IMAGEIO_ABI_VERSION) + " (rebuild the plugin)");
  }
  // Never dlclose'd: decoded cv::Mats do not point into it, but OpenCV's libraries register
  // atexit handlers and threads that must outlive any caller. The Plugin objects live as long,
  // owned by a process-wide list (so LeakSanitizer sees them as reachable, not leaked).
  static std::mutex kept_mu;
  static auto* kept = new std::vector<std::unique_ptr<Plugin>>();
  auto p = std::unique_ptr<Plugin>(new Plugin());
  p->path_ = path;
  p->description_ = table->description != nullptr ? table->description : "";
  p->table_ = table;
  const std::lock_guard<std::mutex> lock(kept_mu);
  kept->push_back(std::move(p));
  return static_cast<const Plugin*>(kept->back().get());
}

std::vector<std::string> ImageIoPluginCandidates() {
  if (const char* env = std::getenv("MCT_IMAGEIO_PLUGIN"); env != nullptr && *env != '\0')
    return {env};
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (ec) return {};
  return {(exe.parent_path() / ".." / "lib" / "mctrack" / MCT_IMAGEIO_PLUGIN_FILE)
              .lexically_normal()
              .string()};
}

Status ImageIoPluginPresent() {
  std::string looked;
  for (const std::string& c : ImageIoPluginCandidates()) {
    std::error_code ec;
    if (fs::exists(c, ec)) return OkStatus();
    looked += (looked.empty() ? "" : ", ") + c;
  }
  if (looked.empty()) looked = "(nowhere: /proc/self/exe unreadable)";
  return MakeError("image I/O plugin not found: looked in " + looked +
                   "; set MCT_IMAGEIO_PLUGIN=/path/to/" MCT_IMAGEIO_PLUGIN_FILE);
}

Result<const Plugin*> FindImageIoPlugin() {
  // A set MCT_IMAGEIO_PLUGIN is used as is: its failure (missing, wrong ABI) is the error.
  if (const char* env = std::getenv("MCT_IMAGEIO_PLUGIN"); env != nullptr && *env != '\0') {
    auto p = LoadImageIoPlugin(env);
    if (!p.ok()) return MakeError(p.error().message + " (from MCT_IMAGEIO_PLUGIN)");
    return p;
  }
  for (const std::string& c : ImageIoPluginCandidates()) {
    std::error_code ec;
    if (fs::exists(c, ec)) return LoadImageIoPlugin(c);
  }
  return ImageIoPluginPresent().error();
}

Result<const Plugin*> DefaultImageIoPlugin() {
  static std::once_flag once;
  static Result<const Plugin*>* found = nullptr;
  std::call_once(once, [] { found = new Result<const Plugin*>(FindImageIoPlugin()); });
  return *found;
}

// --- images ----------------------------------------------------------------------------------
Result<cv::Mat> ReadImage(const Plugin& plugin, const std::string& path, Pixel pixel) {
  if (auto st = CheckMediaFile(path); !st.ok()) return st.error();
  cv::Mat m;
  char err[kErrSize] = "";
  if (plugin.table().read_image(path.c_str(), ToAbi(pixel), AllocMat, &m, err, sizeof(err)) !=
      MCT_IMAGEIO_OK)
    return MakeError(path + ": " + err);
  return m;
}

Result<cv::Mat> ReadImage(const std::string& path, Pixel pixel) {
  auto p = DefaultImageIoPlugin();
  if (!p.ok()) return MakeError(path + ": " + p.error().message);
  return ReadImage(**p, path, pixel);
}

Status DecodeImageInto(const Plugin& plugin, const uint8_t* data, size_t size, Pixel pixel,
                       cv::Mat* dst) {
  if (plugin.table().table_size < sizeof(MctImageioPluginTable) ||
      plugin.table().decode_image == nullptr)
    return MakeError("image I/O plugin " + plugin.path() + ": cannot decode from memory");
  IntoTarget target{dst};
  char err[kErrSize] = "";
  if (plugin.table().decode_image(data, size, ToAbi(pixel), AllocInto, &target, err, sizeof(err)) ==
      MCT_IMAGEIO_OK)
    return OkStatus();
  if (target.rows > 0 && (target.rows != dst->rows || target.cols != dst->cols))
    return MakeError("decoded " + std::to_string(target.cols) + "x" + std::to_string(target.rows) +
                     ", expected " + std::to_string(dst->cols) + "x" + std::to_string(dst->rows));
  return MakeError(err);
}

Status WriteImage(const Plugin& plugin, const std::string& path, const cv::Mat& image) {
  if (image.empty() || image.dims != 2) return MakeError(path + ": cannot write an empty image");
  char err[kErrSize] = "";
  if (plugin.table().write_image(path.c_str(), image.rows, image.cols, image.type(), image.step[0],
                                 image.data, err, sizeof(err)) != MCT_IMAGEIO_OK) {
    const fs::path dir = fs::path(path).parent_path();
    std::error_code ec;
    if (!dir.empty() && !fs::is_directory(dir, ec))
      return MakeError(path + ": no such directory " + dir.string());
    return MakeError(path + ": " + err);
  }
  return OkStatus();
}

Status WriteImage(const std::string& path, const cv::Mat& image) {
  auto p = DefaultImageIoPlugin();
  if (!p.ok()) return MakeError(path + ": " + p.error().message);
  return WriteImage(**p, path, image);
}

// --- video -----------------------------------------------------------------------------------
Result<VideoReader> VideoReader::Open(const Plugin& plugin, const std::string& path) {
  if (auto st = CheckMediaFile(path); !st.ok()) return st.error();
  char err[kErrSize] = "";
  MctImageioVideo* v = plugin.table().video_open(path.c_str(), err, sizeof(err));
  if (v == nullptr) return MakeError(path + ": " + err);
  VideoReader r;
  r.plugin_ = &plugin;
  r.video_ = v;
  r.path_ = path;
  plugin.table().video_info(v, &r.frame_count_, &r.fps_);
  return r;
}

Result<VideoReader> VideoReader::Open(const std::string& path) {
  auto p = DefaultImageIoPlugin();
  if (!p.ok()) return MakeError(path + ": " + p.error().message);
  return Open(**p, path);
}

VideoReader::VideoReader(VideoReader&& o) noexcept { *this = std::move(o); }

VideoReader& VideoReader::operator=(VideoReader&& o) noexcept {
  if (this != &o) {
    Close();
    plugin_ = o.plugin_;
    video_ = o.video_;
    path_ = std::move(o.path_);
    frame_count_ = o.frame_count_;
    fps_ = o.fps_;
    o.video_ = nullptr;
  }
  return *this;
}

VideoReader::~VideoReader() { Close(); }

void VideoReader::Close() {
  if (video_ != nullptr) plugin_->table().video_close(video_);
  video_ = nullptr;
}

Result<bool> VideoReader::Read(cv::Mat* frame, Pixel pixel) {
  if (video_ == nullptr) return MakeError(path_ + ": video is not open");
  *frame = cv::Mat();  // a fresh buffer per frame, as the caller may keep the previous one
  char err[kErrSize] = "";
  const int rc =
      plugin_->table().video_read(video_, ToAbi(pixel), AllocMat, frame, err, sizeof(err));
  if (rc == MCT_IMAGEIO_END) return false;
  if (rc != MCT_IMAGEIO_OK) return MakeError(path_ + ": " + err);
  return true;
}

}  // namespace mct::imageio
