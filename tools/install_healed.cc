// `mctrack install-healed [--config mctrackd.yaml] [--healed FILE]`: installs the calibration
// mctrackd's tracker.auto_heal wrote next to the installed one (STEM.healed.yaml,
// daemon/camera_healer.h) through the one install path of `recalibrate --install`
// (InstallContentAndReload: checked, installed atomically with the previous kept as NAME.prev,
// the service reloaded and watched until it reports the new id), so that `mctrack rollback`
// restores the calibration from before the heal. The healed file is installed as it is (its
// header, the record of each heal, goes with it).
//
// Refused when the healed file was not healed from the calibration installed now (its header's
// healed_from_calibration id, config/install_file.h): a recalibration or a rollback since the
// heal would otherwise be undone by an old heal.
#include <cmath>
#include <cstdio>
#include <memory>
#include <sstream>

#include "config/atomic_file.h"
#include "config/calibration_io.h"
#include "config/install_file.h"
#include "core/base/content_id.h"
#include "core/base/printable_text.h"
#include "tools/common.h"
#include "tools/install_command.h"

namespace mct::tools {
namespace {

struct HealedHeader {
  std::string from_id;               // the calibration it was healed from
  std::vector<std::string> records;  // one line per heal
};

HealedHeader ReadHeader(const std::string& text) {
  HealedHeader h;
  std::istringstream in(text);
  const std::string from = kHealedFromLine, record = kHealRecordLine;
  for (std::string line; std::getline(in, line) && line.rfind('#', 0) == 0;) {
    if (line.rfind(from, 0) == 0) h.from_id = line.substr(from.size());
    if (line.rfind(record, 0) == 0) h.records.push_back(line.substr(record.size()));
  }
  return h;
}

// "cam0 moved 9.8 mm, 1.00 deg" per camera whose pose the heal changed; "" if one is missing.
std::string PrintChanges(const Calibration& installed, const Calibration& healed) {
  int changed = 0;
  for (const CalibratedCamera& h : healed.cameras) {
    const int k = installed.CameraIndex(h.camera.id);
    if (k < 0) return "camera '" + PrintableText(h.camera.id) + "' is not in the installed one";
    const Rigid3d& a = installed.cameras[k].rig_from_camera;
    const double mm = 1e3 * (h.rig_from_camera.translation - a.translation).norm();
    const double deg = a.rotation.angularDistance(h.rig_from_camera.rotation) * 180.0 / M_PI;
    if (mm == 0.0 && deg == 0.0) continue;
    std::printf("%s moved %.1f mm, %.2f deg (healed)\n", PrintableText(h.camera.id).c_str(), mm,
                deg);
    ++changed;
  }
  if (healed.cameras.size() != installed.cameras.size())
    return "it has " + std::to_string(healed.cameras.size()) + " cameras, the installed one " +
           std::to_string(installed.cameras.size());
  if (changed == 0) std::printf("no camera's pose differs from the installed one\n");
  return "";
}

int InstallHealed(const InstallArgs& a, std::string healed_path) {
  const std::string cmd = "install-healed";
  auto target = PrepareInstall(a);
  if (!target.ok()) return Fail(cmd, target.error().message);
  if (!target->installed) return Fail(cmd, target->path + " does not exist: nothing was healed");
  if (healed_path.empty()) healed_path = HealedCalibrationPath(target->path);
  auto healed_bytes = ReadFileToString(healed_path);
  if (!healed_bytes.ok()) return Fail(cmd, healed_bytes.error().message);
  auto installed_bytes = ReadFileToString(target->path);
  if (!installed_bytes.ok()) return Fail(cmd, installed_bytes.error().message);
  const std::string installed_id = ContentId(*installed_bytes);
  if (ContentId(*healed_bytes) == installed_id) {
    std::printf("%s is already installed (calibration %s): nothing to do\n", healed_path.c_str(),
                installed_id.c_str());
    return 0;
  }
  const HealedHeader header = ReadHeader(*healed_bytes);
  if (header.from_id.empty())
    return Fail(cmd, healed_path + " has no '" + kHealedFromLine +
                         "' line: not a file mctrackd's auto-heal wrote");
  if (header.from_id != installed_id)
    return Fail(cmd, "not installed: " + healed_path + " was healed from calibration " +
                         PrintableText(header.from_id) + ", but " + target->path +
                         " is calibration " + installed_id +
                         " now (installed or rolled back since the heal): stale; the service "
                         "heals again on the calibration it runs if a camera is still off");
  auto healed = ParseCalibration(healed_path, *healed_bytes);
  if (!healed.ok()) return Fail(cmd, healed.error().message);
  for (const std::string& r : header.records) std::printf("heal: %s\n", r.c_str());
  if (std::string why = PrintChanges(*target->installed, *healed); !why.empty())
    return Fail(cmd, "not installed: " + healed_path + ": " + why);
  std::fflush(stdout);
  return InstallContentAndReload(*target, a, *healed, *healed_bytes,
                                 "healed from " + installed_id + ", the installed rig frame", cmd);
}

}  // namespace

void RegisterInstallHealed(CLI::App& app, int* exit_code) {
  auto a = std::make_shared<InstallArgs>();
  auto healed = std::make_shared<std::string>();
  CLI::App* sub = app.add_subcommand(
      "install-healed",
      "Install the calibration mctrackd's tracker.auto_heal wrote next to the installed one "
      "(STEM.healed.yaml): says what each heal changed, refuses a file not healed from the "
      "calibration installed now, installs it atomically with the previous kept as NAME.prev "
      "(`mctrack rollback` restores it), then asks the running mctrackd to reload and waits "
      "until it reports the new calibration id. Exit 0 done (or no service running), 1 refused "
      "or an error, 4 installed but the service did not confirm it.");
  AddInstallFlags(sub, a.get(), false);
  sub->add_option("--healed", *healed,
                  "The healed calibration (default: STEM.healed.yaml next to the installed one)");
  sub->callback([a, healed, exit_code] { *exit_code = InstallHealed(*a, *healed); });
}

}  // namespace mct::tools
