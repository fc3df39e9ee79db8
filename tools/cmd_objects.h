// Several objects in `mctrack recalibrate` (--objects, automatic grouping) and the add-object
// subcommand (RegisterAddObject in tools/common.h's list).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "config/output_set.h"
#include "core/mapping/certificate.h"
#include "core/mapping/hypotheses.h"
#include "core/mapping/multi_object.h"
#include "tools/common.h"
#include "tools/install_command.h"

namespace mct::tools {

// True with --objects, or when some marker pair seen together does not move rigidly (then
// *note says which); false: the single-object path, unchanged. built (may be null) receives the
// session's IPPE hypotheses the check was made on (unset with --objects or when they cannot be
// built), for RunMapper; pairs (may be null) the marker pairs it measured (unset with --objects),
// for RecalibrateObjects.
bool WantsSeveralObjects(const DetectionSession& session, const MultiObjectOptions& options,
                         std::string* note,
                         std::optional<mapping::BuiltHypotheses>* built = nullptr,
                         std::optional<std::vector<PairRigidity>>* pairs = nullptr);

// Maps the objects, judges each with the certificate (on its own detections under the joint
// solution) and writes the set into *out (when given); with a target (--install) installs it as
// recalibrate's one object (tools/install_command.h): the installed rig frame kept, compared per
// camera and per object and marker, installed objects the session did not map kept. Returns the
// exit code (3: a certificate failed, as recalibrate). pairs (may be null): WantsSeveralObjects',
// not measured again.
int RecalibrateObjects(const std::string& input, const std::string& out_dir, OutputSet* out,
                       const DetectionSession& session, const MultiObjectOptions& options,
                       const CertificateOptions& certificate, InstallTarget* target,
                       const InstallArgs& install,
                       const std::vector<PairRigidity>* pairs = nullptr);

void RegisterAddObject(CLI::App& app, int* exit_code);

// summary.json's fit figures (format .. warnings) of a mapping (tools/cmd_recalibrate.cc).
nlohmann::ordered_json FitJson(const std::string& input, const MapperSummary& summary);
nlohmann::ordered_json CertificateJsonOf(const Certificate& certificate);
void PrintCertificateOf(const Certificate& certificate);

}  // namespace mct::tools
