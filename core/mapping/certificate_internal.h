// Shared by certificate.cc and certificate_verdict.cc (not part of the API).
#pragma once

#include "core/mapping/certificate.h"

namespace mct::certificate {

// MapperSummary::skipped's key of frames re-solved from another IPPE solution (mapper.cc).
inline constexpr const char* kReSolvedReason =
    "frame: re-solved from another IPPE solution after the bundle adjustment";

// Sets c->verdict, reasons and record_next from the measurements already in *c.
void Judge(const MapperResult& result, const CertificateOptions& o, Certificate* c);

}  // namespace mct::certificate
