// mctrack: one binary, thin subcommands (simulate, detect, recalibrate, add-object, report,
// import, transfer-error, listen, markers, intrinsics, record, rollback).
#include <cstdio>

#include "tools/cmd_objects.h"
#include "tools/common.h"

int main(int argc, char** argv) {
  CLI::App app{
      "mctrack - multi-camera square-marker tracking: simulate a rig, detect markers, "
      "recalibrate cameras and marker object (MC-Mapper), compare with ground truth.\n"
      "Units: m, ns, px; quaternions [w,x,y,z]; a_from_b maps points of frame b into frame a."};
  app.require_subcommand(1);
  app.set_version_flag("--version", "mctrack 0.1.0");
  int exit_code = 0;
  mct::tools::RegisterSimulate(app, &exit_code);
  mct::tools::RegisterDetect(app, &exit_code);
  mct::tools::RegisterRecalibrate(app, &exit_code);
  mct::tools::RegisterAddObject(app, &exit_code);
  mct::tools::RegisterReport(app, &exit_code);
  mct::tools::RegisterImport(app, &exit_code);
  mct::tools::RegisterListen(app, &exit_code);
  mct::tools::RegisterMarkers(app, &exit_code);
  mct::tools::RegisterIntrinsics(app, &exit_code);
  mct::tools::RegisterRecord(app, &exit_code);
  mct::tools::RegisterSnapshot(app, &exit_code);
  mct::tools::RegisterRollback(app, &exit_code);
  mct::tools::RegisterInstallHealed(app, &exit_code);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }
  return exit_code;
}
