// The id of a file's content: FNV-1a 64 of its bytes as 16 hex digits. mctrackd reports the
// calibration it runs by this id (tracker_status_t.calibration_id), and `mctrack recalibrate
// --install` computes it of what it installed to see the service take it. An id, not a
// security measure.
#pragma once

#include <string>

namespace mct {

std::string ContentId(const std::string& bytes);

}  // namespace mct
