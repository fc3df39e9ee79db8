// Hand-written recursive descent over the fixed frame-line shape; numbers via std::from_chars
// (correctly rounded, so values equal what a full JSON parser gives).
#include "config/detections_fast.h"

#include <charconv>
#include <cmath>
#include <limits>

namespace mct::config_internal {
namespace {

class Cursor {
 public:
  explicit Cursor(std::string_view s) : p_(s.data()), end_(s.data() + s.size()) {}
  void Ws() {
    while (p_ < end_ && (*p_ == ' ' || *p_ == '\t' || *p_ == '\r' || *p_ == '\n')) ++p_;
  }
  bool Eat(char c) {
    Ws();
    if (p_ < end_ && *p_ == c) {
      ++p_;
      return true;
    }
    return false;
  }
  bool Peek(char c) {
    Ws();
    return p_ < end_ && *p_ == c;
  }
  bool AtEnd() {
    Ws();
    return p_ == end_;
  }
  bool String(std::string_view* s) {
    if (!Eat('"')) return false;
    const char* start = p_;
    while (p_ < end_ && *p_ != '"') {
      if (*p_ == '\\' || static_cast<unsigned char>(*p_) < 0x20) return false;
      ++p_;
    }
    if (p_ == end_) return false;
    *s = std::string_view(start, static_cast<size_t>(p_ - start));
    ++p_;
    return true;
  }
  bool Int(int64_t* v) {
    Ws();
    const auto r = std::from_chars(p_, end_, *v);
    if (r.ec != std::errc() || r.ptr == p_) return false;
    if (r.ptr < end_ && (*r.ptr == '.' || *r.ptr == 'e' || *r.ptr == 'E')) return false;
    p_ = r.ptr;
    return true;
  }
  bool Double(double* v) {
    Ws();
    if (p_ == end_ || !(*p_ == '-' || (*p_ >= '0' && *p_ <= '9'))) return false;  // no inf/nan
    const auto r = std::from_chars(p_, end_, *v);
    if (r.ec != std::errc() || !std::isfinite(*v)) return false;
    p_ = r.ptr;
    return true;
  }

 private:
  const char* p_;
  const char* end_;
};

bool Detection(Cursor* c, MarkerObservation* o) {
  if (!c->Eat('{')) return false;
  bool have_id = false, have_corners = false;
  do {
    std::string_view key;
    if (!c->String(&key) || !c->Eat(':')) return false;
    if (key == "id" && !have_id) {
      int64_t id = 0;
      if (!c->Int(&id) || id < 0 || id > std::numeric_limits<int>::max()) return false;
      o->id = static_cast<int>(id);
      have_id = true;
    } else if (key == "corners" && !have_corners) {
      if (!c->Eat('[')) return false;
      for (int i = 0; i < 4; ++i) {
        if ((i > 0 && !c->Eat(',')) || !c->Eat('[') || !c->Double(&o->corners[i].x()) ||
            !c->Eat(',') || !c->Double(&o->corners[i].y()) || !c->Eat(']'))
          return false;
      }
      if (!c->Eat(']')) return false;
      have_corners = true;
    } else {
      return false;
    }
  } while (c->Eat(','));
  return have_id && have_corners && c->Eat('}');
}

bool Cameras(Cursor* c, RawFrameLine* out) {
  if (!c->Eat('{')) return false;
  if (c->Eat('}')) return true;
  do {
    std::string_view id;
    if (!c->String(&id) || !c->Eat(':') || !c->Eat('[')) return false;
    out->cameras.emplace_back(std::string(id), std::vector<MarkerObservation>());
    auto& list = out->cameras.back().second;
    if (c->Eat(']')) continue;
    do {
      list.emplace_back();
      if (!Detection(c, &list.back())) return false;
    } while (c->Eat(','));
    if (!c->Eat(']')) return false;
  } while (c->Eat(','));
  return c->Eat('}');
}

}  // namespace

bool FastParseFrameLine(std::string_view line, RawFrameLine* out) {
  out->cameras.clear();
  Cursor c(line);
  if (!c.Eat('{')) return false;
  bool have_frame = false, have_t = false, have_cameras = false;
  do {
    std::string_view key;
    if (!c.String(&key) || !c.Eat(':')) return false;
    if (key == "frame" && !have_frame) {
      if (!c.Int(&out->frame)) return false;
      have_frame = true;
    } else if (key == "t_ns" && !have_t) {
      if (!c.Int(&out->t_ns)) return false;
      have_t = true;
    } else if (key == "cameras" && !have_cameras) {
      if (!Cameras(&c, out)) return false;
      have_cameras = true;
    } else {
      return false;
    }
  } while (c.Eat(','));
  return have_frame && have_t && have_cameras && c.Eat('}') && c.AtEnd();
}

}  // namespace mct::config_internal
