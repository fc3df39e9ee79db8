// AddOfflineDetectorFlags, ApplyOfflineDetectorFlags (tools/detector_flags.h).
#include "tools/detector_flags.h"

#include <cctype>

namespace mct::tools {

bool OfflineDetectorFlags::Any() const {
  return rescue_rejected || rescue_clear || no_rescue || model_fit || no_model_fit ||
         model_psf_shape || no_model_psf_shape || model_psf_oriented || no_model_psf_oriented ||
         model_response;
}

void AddOfflineDetectorFlags(CLI::App* sub, OfflineDetectorFlags* f, const std::string& scope) {
  const auto help = [&scope](std::string text) {
    if (scope.empty()) text[0] = static_cast<char>(std::toupper(text[0]));
    return scope + text;
  };
  sub->add_flag("--rescue-rejected", f->rescue_rejected,
                help("the default: read the candidates OpenCV fails to decode again from their "
                     "module centres (small, blurred and close-packed markers; verified like "
                     "tracked ones)"));
  sub->add_flag("--rescue-clear", f->rescue_clear,
                help("of those, keep only the rescued markers whose edge levels are measured clear "
                     "(fewer markers, each better measured; docs/benchmarks.md)"))
      ->excludes("--rescue-rejected");
  sub->add_flag("--no-rescue", f->no_rescue,
                help("only the markers OpenCV's own decoding finds (the tracking service's)"))
      ->excludes("--rescue-rejected")
      ->excludes("--rescue-clear");
  sub->add_flag("--model-fit", f->model_fit,
                help("the default: refine every marker's corners by fitting a model of the whole "
                     "marker (its bits, border and quiet zone under a fitted blur) to its pixels: "
                     "scale-true corners of small blurred markers (docs/benchmarks.md)"));
  sub->add_flag("--no-model-fit", f->no_model_fit,
                help("keep the --refinement corners (edge lines: the tracking service's, ~30x "
                     "faster offline, biased by up to ~0.3 % under strong blur or sharpening)"))
      ->excludes("--model-fit");
  sub->add_flag(
      "--model-psf-shape", f->model_psf_shape,
      help("the default with the model fit: fit the blur's shape too (a peaked or "
           "flat-topped PSF, e.g. defocus, or a camera's sharpening), not only its width"));
  sub->add_flag(
         "--no-model-psf-shape", f->no_model_psf_shape,
         help("one Gaussian of fitted width (and elongation) only: half the model fit's cost, "
              "biased under sharpening and defocus"))
      ->excludes("--model-psf-shape");
  sub->add_flag("--model-psf-oriented", f->model_psf_oriented,
                help("the default with the model fit: let the blur be longer along one direction "
                     "(motion during the exposure, astigmatism), fitted per marker"));
  sub->add_flag("--no-model-psf-oriented", f->no_model_psf_oriented,
                help("a round blur only: ~25 instead of ~70 ms per marker (with the PSF's shape; "
                     "docs/benchmarks.md), biased under motion blur"))
      ->excludes("--model-psf-oriented");
  sub->add_flag("--model-response", f->model_response,
                help("with the model fit, fit each marker's response too: the recorded grey a "
                     "power of the light, its exponent as --response-gamma's (off by default: "
                     "right for gamma curves, wrong for a knee; docs/benchmarks.md)"));
}

Status ApplyOfflineDetectorFlags(const OfflineDetectorFlags& f, MarkerDetectorOptions* o) {
  if (f.no_model_fit && (f.model_psf_shape || f.model_psf_oriented || f.model_response))
    return MakeError(std::string(f.model_psf_shape      ? "--model-psf-shape"
                                 : f.model_psf_oriented ? "--model-psf-oriented"
                                                        : "--model-response") +
                     " refines the model fit that --no-model-fit turns off");
  if (f.no_rescue || f.rescue_clear) o->rescue_rejected = false;
  if (f.rescue_clear) o->rescue_clear = true;
  if (f.no_model_fit) o->model_fit = false;
  if (f.no_model_fit || f.no_model_psf_shape) o->model.psf_shape = false;
  if (f.no_model_fit || f.no_model_psf_oriented) o->model.psf_oriented = false;
  if (f.model_response) o->model.fit_response = true;
  return OkStatus();
}

}  // namespace mct::tools
