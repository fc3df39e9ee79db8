// The recalibration certificate (core/mapping/certificate.h) as summary.json's "certificate"
// object (docs/formats.md) and as the lines `mctrack recalibrate` prints.
#pragma once

#include <nlohmann/json.hpp>

#include "core/mapping/certificate.h"

namespace mct::tools {

nlohmann::ordered_json CertificateJson(const Certificate& c);
void PrintCertificate(const Certificate& c);

}  // namespace mct::tools
