#include "drape/motion/bvh.hpp"

#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <vector>

#include "drape/error.hpp"
#include "drape/io/file.hpp"

namespace drape {
namespace {

constexpr std::size_t kMaxFileBytes = std::size_t(1) << 31;
constexpr int kMaxJoints = 4096;
constexpr long kMaxValues = 50'000'000;  // frames x max(channels, joints): bounds what is allocated

enum class Channel { Xpos, Ypos, Zpos, Xrot, Yrot, Zrot };

// Splits text into whitespace-separated tokens, remembering each token's line for messages.
class Tokenizer {
 public:
  Tokenizer(std::string_view text, const std::string& source) : text_(text), source_(source) {}

  bool next(std::string_view& tok) {
    while (pos_ < text_.size()) {
      const char c = text_[pos_];
      if (c == '\n') {
        ++line_;
        ++pos_;
      } else if (c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v') {
        ++pos_;
      } else {
        break;
      }
    }
    if (pos_ >= text_.size()) return false;
    const std::size_t start = pos_;
    while (pos_ < text_.size() && !std::isspace(static_cast<unsigned char>(text_[pos_]))) ++pos_;
    tok = text_.substr(start, pos_ - start);
    return true;
  }

  std::string_view expect_any(const char* what) {
    std::string_view tok;
    if (!next(tok)) fail(std::string("file ends where ") + what + " was expected");
    return tok;
  }

  void expect(std::string_view want) {
    std::string_view tok = expect_any(std::string(want).c_str());
    if (tok != want) fail("expected '" + std::string(want) + "' but found '" + std::string(tok) + "'");
  }

  double number(const char* what) {
    std::string_view tok = expect_any(what);
    double v = 0;
    const auto res = std::from_chars(tok.data(), tok.data() + tok.size(), v);
    if (res.ec != std::errc() || res.ptr != tok.data() + tok.size())
      fail(std::string("expected ") + what + " but found '" + std::string(tok.substr(0, 40)) + "'");
    if (!std::isfinite(v)) fail(std::string(what) + " is not finite");
    return v;
  }

  long integer(const char* what) {
    std::string_view tok = expect_any(what);
    long v = 0;
    const auto res = std::from_chars(tok.data(), tok.data() + tok.size(), v);
    if (res.ec != std::errc() || res.ptr != tok.data() + tok.size())
      fail(std::string("expected ") + what + " but found '" + std::string(tok.substr(0, 40)) + "'");
    return v;
  }

  [[noreturn]] void fail(const std::string& msg) const {
    throw Error(source_ + ":" + std::to_string(line_) + ": " + msg);
  }

 private:
  std::string_view text_;
  const std::string& source_;
  std::size_t pos_ = 0;
  int line_ = 1;
};

struct JointChannels {
  std::vector<Channel> channels;
};

Channel parse_channel(Tokenizer& tz, std::string_view tok) {
  static const std::array<std::pair<std::string_view, Channel>, 6> names{{
      {"Xposition", Channel::Xpos}, {"Yposition", Channel::Ypos}, {"Zposition", Channel::Zpos},
      {"Xrotation", Channel::Xrot}, {"Yrotation", Channel::Yrot}, {"Zrotation", Channel::Zrot}}};
  for (const auto& [name, ch] : names)
    if (tok == name) return ch;
  tz.fail("unknown channel '" + std::string(tok) + "'");
}

Vec3 parse_offset(Tokenizer& tz) {
  tz.expect("OFFSET");
  Vec3 o;
  for (int i = 0; i < 3; ++i) o[i] = tz.number("an OFFSET value");
  return o;
}

// Parses "NAME { OFFSET .. CHANNELS .. children }" after ROOT/JOINT.
void parse_joint(Tokenizer& tz, int parent, Skeleton& sk, std::vector<JointChannels>& chans, int depth) {
  if (depth > 256) tz.fail("hierarchy nests deeper than 256 joints");
  std::string name(tz.expect_any("a joint name"));
  if (name == "{") tz.fail("joint has no name");
  if (sk.find(name) >= 0) tz.fail("joint name '" + name + "' appears twice");
  if (sk.joint_count() >= kMaxJoints) tz.fail("more than " + std::to_string(kMaxJoints) + " joints");
  const int index = sk.joint_count();
  sk.joint_names.push_back(name);
  sk.parents.push_back(parent);
  tz.expect("{");
  sk.offsets.push_back(parse_offset(tz));
  chans.emplace_back();
  tz.expect("CHANNELS");
  const long n = tz.integer("a channel count");
  if (n < 0 || n > 6) tz.fail("joint '" + name + "' declares " + std::to_string(n) + " channels (0 to 6 allowed)");
  for (long i = 0; i < n; ++i) {
    const Channel ch = parse_channel(tz, tz.expect_any("a channel name"));
    for (Channel seen : chans[index].channels)
      if (seen == ch) tz.fail("joint '" + name + "' lists a channel twice");
    chans[index].channels.push_back(ch);
  }
  for (;;) {
    std::string_view tok = tz.expect_any("JOINT, End or '}'");
    if (tok == "}") return;
    if (tok == "JOINT") {
      parse_joint(tz, index, sk, chans, depth + 1);
    } else if (tok == "End") {
      tz.expect("Site");
      tz.expect("{");
      sk.end_sites.push_back({index, parse_offset(tz)});
      tz.expect("}");
    } else {
      tz.fail("expected JOINT, End or '}' in joint '" + name + "' but found '" + std::string(tok) + "'");
    }
  }
}

Quat axis_rotation(Channel ch, double degrees) {
  const double r = degrees * M_PI / 180.0;
  switch (ch) {
    case Channel::Xrot: return Quat(Eigen::AngleAxisd(r, Vec3::UnitX()));
    case Channel::Yrot: return Quat(Eigen::AngleAxisd(r, Vec3::UnitY()));
    default: return Quat(Eigen::AngleAxisd(r, Vec3::UnitZ()));
  }
}

}  // namespace

Motion parse_bvh(std::string_view text, const std::string& source) {
  if (text.size() > kMaxFileBytes) throw Error(source + ": file is larger than 2 GiB");
  if (text.find('\0') != std::string_view::npos) throw Error(source + ": not a text file (contains NUL bytes)");
  Tokenizer tz(text, source);
  Motion m;
  std::vector<JointChannels> chans;
  tz.expect("HIERARCHY");
  std::string_view tok = tz.expect_any("ROOT");
  if (tok != "ROOT") tz.fail("expected ROOT but found '" + std::string(tok) + "'");
  parse_joint(tz, -1, m.skeleton, chans, 0);
  tok = tz.expect_any("MOTION");
  if (tok == "ROOT") tz.fail("more than one ROOT; Drape reads one skeleton per file");
  if (tok != "MOTION") tz.fail("expected MOTION but found '" + std::string(tok) + "'");
  tz.expect("Frames:");
  const long frames = tz.integer("a frame count");
  tz.expect("Frame");
  tz.expect("Time:");
  m.frame_time = tz.number("a frame time");
  if (frames < 1) tz.fail("frame count must be at least 1, found " + std::to_string(frames));
  if (!(m.frame_time > 0) || m.frame_time > 3600) tz.fail("frame time must be in (0, 3600] seconds");
  long channel_count = 0;
  for (const auto& c : chans) channel_count += long(c.channels.size());
  if (channel_count == 0) tz.fail("no joint has any channels, so there is no motion to read");
  const long joints = m.skeleton.joint_count();
  if (frames > kMaxValues / std::max(channel_count, joints))
    tz.fail("frame count " + std::to_string(frames) + " is absurdly large for " + std::to_string(joints) + " joints");
  // Every value takes at least two bytes ("0 "), which bounds a lying frame count before allocating.
  if (std::size_t(frames) * std::size_t(channel_count) > text.size())
    tz.fail("file declares " + std::to_string(frames) + " frames but is too short to hold them");

  const int J = m.skeleton.joint_count();
  m.frames = int(frames);
  m.rotations.assign(std::size_t(frames) * J, Quat::Identity());
  m.translations.resize(std::size_t(frames) * J);
  for (long f = 0; f < frames; ++f) {
    for (int j = 0; j < J; ++j) {
      Quat r = Quat::Identity();
      Vec3 t = m.skeleton.offsets[j];
      for (Channel ch : chans[j].channels) {
        const double v = tz.number("a motion value");
        if (ch == Channel::Xpos || ch == Channel::Ypos || ch == Channel::Zpos) {
          t[int(ch) - int(Channel::Xpos)] = v;
        } else {
          r = r * axis_rotation(ch, v);
        }
      }
      m.rotations[std::size_t(f) * J + j] = r.normalized();
      m.translations[std::size_t(f) * J + j] = t;
    }
  }
  std::string_view extra;
  if (tz.next(extra)) tz.fail("unexpected data after the last frame: '" + std::string(extra.substr(0, 40)) + "'");
  return m;
}

Motion read_bvh(const std::string& path) { return parse_bvh(read_file(path, kMaxFileBytes, "2 GiB"), path); }

std::string format_bvh(const Motion& m) {
  m.validate();
  const Skeleton& sk = m.skeleton;
  std::ostringstream out;
  out.precision(9);
  out << "HIERARCHY\n";
  std::vector<std::vector<int>> children(sk.joint_count());
  std::vector<std::vector<int>> ends(sk.joint_count());
  for (int j = 0; j < sk.joint_count(); ++j)
    if (sk.parents[j] >= 0) children[sk.parents[j]].push_back(j);
  for (std::size_t e = 0; e < sk.end_sites.size(); ++e) ends[sk.end_sites[e].parent].push_back(int(e));
  // The file lists joints depth-first, so the motion values follow that order, not the index order.
  std::vector<int> order;
  const auto emit = [&](auto&& self, int j, int depth) -> void {
    order.push_back(j);
    const std::string pad(2 * depth, ' ');
    const Vec3& o = sk.offsets[j];
    out << pad << (sk.parents[j] < 0 ? "ROOT " : "JOINT ") << sk.joint_names[j] << "\n" << pad << "{\n";
    out << pad << "  OFFSET " << o.x() << " " << o.y() << " " << o.z() << "\n";
    out << pad << "  CHANNELS " << (sk.parents[j] < 0 ? "6 Xposition Yposition Zposition " : "3 ")
        << "Zrotation Xrotation Yrotation\n";
    for (int c : children[j]) self(self, c, depth + 1);
    for (int e : ends[j]) {
      const Vec3& eo = sk.end_sites[e].offset;
      out << pad << "  End Site\n" << pad << "  {\n" << pad << "    OFFSET " << eo.x() << " " << eo.y() << " "
          << eo.z() << "\n" << pad << "  }\n";
    }
    out << pad << "}\n";
  };
  for (int j = 0; j < sk.joint_count(); ++j)
    if (sk.parents[j] < 0) emit(emit, j, 0);
  out << "MOTION\nFrames: " << m.frames << "\nFrame Time: " << m.frame_time << "\n";
  for (int f = 0; f < m.frames; ++f) {
    for (std::size_t n = 0; n < order.size(); ++n) {
      const int j = order[n];
      if (sk.parents[j] < 0) {
        const Vec3& t = m.translation(f, j);
        out << t.x() << " " << t.y() << " " << t.z() << " ";
      }
      // R = Rz(a) Rx(b) Ry(c)
      const Eigen::Vector3d e = m.rotation(f, j).toRotationMatrix().eulerAngles(2, 0, 1) * (180.0 / M_PI);
      out << e[0] << " " << e[1] << " " << e[2] << (n + 1 < order.size() ? " " : "");
    }
    out << "\n";
  }
  return out.str();
}

void write_bvh(const std::string& path, const Motion& motion) { write_file_atomically(path, format_bvh(motion)); }

}  // namespace drape
