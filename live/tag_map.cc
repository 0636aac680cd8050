// The tag map of a live unit (live/tag_map.h; the layout is documented in
// docs/live.md "Tag map"): parsed with toml++, every error naming the file,
// the line (toml++'s source regions) and the key, before anything connects.

#include "live/tag_map.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string_view>

#include <toml++/toml.h>

#include "formats/text.h"

namespace hrsg::live {

const char* ToString(RegisterTable t) { return t == RegisterTable::kHolding ? "holding" : "input"; }

const char* ToString(ValueType t) {
  switch (t) {
    case ValueType::kInt16: return "int16";
    case ValueType::kUint16: return "uint16";
    case ValueType::kInt32: return "int32";
    case ValueType::kUint32: return "uint32";
    case ValueType::kFloat32: return "float32";
  }
  return "?";
}

int Tag::RegisterCount() const { return (type == ValueType::kInt16 || type == ValueType::kUint16) ? 1 : 2; }

const Tag* TagMap::Find(const std::string& role) const {
  const auto it = tags.find(role);
  return it == tags.end() ? nullptr : &it->second;
}

const std::vector<std::string>& RequiredRoles() {
  static const std::vector<std::string> kRoles{"y", "x2", "t_in", "tgt", "steam_flow", "u"};
  return kRoles;
}

const std::vector<std::string>& OptionalRoles() {
  static const std::vector<std::string> kRoles{"r", "t", "mode"};
  return kRoles;
}

const char* RoleUnit(const std::string& role) {
  if (role == "y" || role == "x2" || role == "t_in" || role == "tgt" || role == "r") return "degC";
  if (role == "steam_flow" || role == "u") return "kg/s";
  if (role == "t") return "s";
  if (role == "mode") return "";
  throw std::invalid_argument("tag map: unknown role '" + role + "'");
}

namespace {

const char* WordOrderName(WordOrder w) { return w == WordOrder::kHighFirst ? "high_first" : "low_first"; }
const char* ByteOrderName(ByteOrder b) { return b == ByteOrder::kBig ? "big" : "swapped"; }

bool IsRole(const std::string& role) {
  const auto& req = RequiredRoles();
  const auto& opt = OptionalRoles();
  return std::find(req.begin(), req.end(), role) != req.end() || std::find(opt.begin(), opt.end(), role) != opt.end();
}

std::string JoinList(const std::vector<std::string>& items) {
  std::string out;
  for (const auto& s : items) out += (out.empty() ? "" : ", ") + s;
  return out;
}

const char* TypeName(const toml::node& n) {
  switch (n.type()) {
    case toml::node_type::table: return "a table";
    case toml::node_type::array: return "an array";
    case toml::node_type::string: return "a string";
    case toml::node_type::integer: return "an integer";
    case toml::node_type::floating_point: return "a float";
    case toml::node_type::boolean: return "a boolean";
    default: return "a date or time";
  }
}

/// Reads one document, every error "ORIGIN:LINE: KEY: what".
class Reader {
 public:
  Reader(std::string origin, std::string_view text) : origin_(std::move(origin)), text_(text) {}

  [[noreturn]] void Fail(int line, const std::string& key, const std::string& what) const {
    std::string msg = origin_ + ":" + std::to_string(line) + ": ";
    if (!key.empty()) msg += key + ": ";
    throw std::runtime_error(msg + what);
  }
  [[noreturn]] void Fail(const toml::node* node, const std::string& key, const std::string& what) const {
    Fail(node ? static_cast<int>(node->source().begin.line) : 1, key, what);
  }

  toml::table Parse() const {
    try {
      return toml::parse(text_, std::string_view(origin_));
    } catch (const toml::parse_error& err) {
      const int line = static_cast<int>(err.source().begin.line);
      const std::string desc(err.description());
      // toml++ refuses a second [tags.ROLE]: say what it means for a map.
      const std::string marker = "cannot redefine existing table 'tags.";
      const auto at = desc.find(marker);
      if (at != std::string::npos) {
        const auto end = desc.find('\'', at + marker.size());
        const std::string role = desc.substr(at + marker.size(), end - at - marker.size());
        Fail(line, "tags." + role, "role '" + role + "' given twice (a role has one [tags." + role + "] table)");
      }
      Fail(line, "", "not valid TOML: " + desc);
    }
  }

  void OnlyKeys(const toml::table& t, const std::string& prefix, const std::set<std::string>& allowed) const {
    for (auto&& [k, v] : t) {
      const std::string name(k.str());
      if (!allowed.count(name)) {
        std::string list;
        for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
        Fail(&v, prefix + name, "unknown key (allowed here: " + list + ")");
      }
    }
  }

  double Number(const toml::node& n, const std::string& key) const {
    double v = 0.0;
    if (auto i = n.as_integer()) v = static_cast<double>(i->get());
    else if (auto f = n.as_floating_point()) v = f->get();
    else Fail(&n, key, std::string("expected a number, got ") + TypeName(n));
    if (!std::isfinite(v)) Fail(&n, key, "must be a finite number");
    return v;
  }

  std::int64_t Integer(const toml::node& n, const std::string& key, std::int64_t lo, std::int64_t hi) const {
    auto i = n.as_integer();
    if (!i) Fail(&n, key, std::string("expected an integer, got ") + TypeName(n));
    const std::int64_t v = i->get();
    if (v < lo || v > hi)
      Fail(&n, key, "value " + std::to_string(v) + " outside " + std::to_string(lo) + ".." + std::to_string(hi));
    return v;
  }

  std::string String(const toml::node& n, const std::string& key) const {
    auto s = n.as_string();
    if (!s) Fail(&n, key, std::string("expected a string, got ") + TypeName(n));
    return s->get();
  }

  template <class E>
  E Choice(const toml::node& n, const std::string& key, const std::vector<std::pair<const char*, E>>& choices) const {
    const std::string s = String(n, key);
    std::vector<std::string> names;
    for (const auto& [name, value] : choices) {
      if (s == name) return value;
      names.emplace_back(std::string("\"") + name + "\"");
    }
    Fail(&n, key, "\"" + s + "\" is not one of " + JoinList(names));
  }

  Tag ReadTag(const std::string& role, const toml::node& node) const {
    const std::string p = "tags." + role;
    const toml::table* t = node.as_table();
    if (!t) Fail(&node, p, std::string("expected a table, got ") + TypeName(node));
    const bool mode = role == "mode";
    std::set<std::string> allowed{"unit_id", "table", "address", "type", "word_order", "byte_order",
                                  "scale", "offset", "unit", "min", "max"};
    if (mode) allowed.insert("good_values");
    if (!mode && t->get("good_values"))
      Fail(t->get("good_values"), p + ".good_values", "only the mode role has good_values");
    OnlyKeys(*t, p + ".", allowed);
    Tag tag;
    tag.role = role;
    tag.line = static_cast<int>(node.source().begin.line);
    auto req = [&](const char* k) -> const toml::node& {
      const toml::node* n = t->get(k);
      if (!n) Fail(tag.line, p + "." + k, "missing required key");
      return *n;
    };
    if (const toml::node* n = t->get("unit_id")) tag.unit_id = static_cast<int>(Integer(*n, p + ".unit_id", 0, 255));
    tag.table = Choice<RegisterTable>(req("table"), p + ".table",
                                      {{"holding", RegisterTable::kHolding}, {"input", RegisterTable::kInput}});
    tag.type = Choice<ValueType>(req("type"), p + ".type",
                                 {{"int16", ValueType::kInt16},
                                  {"uint16", ValueType::kUint16},
                                  {"int32", ValueType::kInt32},
                                  {"uint32", ValueType::kUint32},
                                  {"float32", ValueType::kFloat32}});
    const toml::node& addr = req("address");
    tag.address = static_cast<int>(Integer(addr, p + ".address", 0, 65535));
    if (tag.address + tag.RegisterCount() > 65536)
      Fail(&addr, p + ".address",
           "address " + std::to_string(tag.address) + " + " + std::to_string(tag.RegisterCount()) +
               " registers runs past 65535");
    if (const toml::node* n = t->get("word_order"))
      tag.word_order = Choice<WordOrder>(*n, p + ".word_order",
                                         {{"high_first", WordOrder::kHighFirst}, {"low_first", WordOrder::kLowFirst}});
    if (const toml::node* n = t->get("byte_order"))
      tag.byte_order = Choice<ByteOrder>(*n, p + ".byte_order", {{"big", ByteOrder::kBig}, {"swapped", ByteOrder::kSwapped}});
    if (const toml::node* n = t->get("scale")) {
      tag.scale = Number(*n, p + ".scale");
      if (tag.scale == 0.0) Fail(n, p + ".scale", "must not be 0");
    }
    if (const toml::node* n = t->get("offset")) tag.offset = Number(*n, p + ".offset");
    const std::string want = RoleUnit(role);
    if (mode) {
      if (const toml::node* n = t->get("unit")) {
        tag.unit = String(*n, p + ".unit");
        if (!tag.unit.empty()) Fail(n, p + ".unit", "the mode word has no unit (\"\"), got \"" + tag.unit + "\"");
      }
      if (tag.type == ValueType::kFloat32) Fail(t->get("type"), p + ".type", "the mode word is an integer type, not float32");
      if (tag.scale != 1.0 || tag.offset != 0.0)
        Fail(tag.line, p + ".scale", "the mode word is compared raw: scale 1 and offset 0");
      if (t->get("min") || t->get("max"))
        Fail(t->get("min") ? t->get("min") : t->get("max"), p + (t->get("min") ? ".min" : ".max"),
             "the mode word has good_values, not a range");
      const toml::node& gv = req("good_values");
      const toml::array* arr = gv.as_array();
      if (!arr) Fail(&gv, p + ".good_values", std::string("expected an array of integers, got ") + TypeName(gv));
      if (arr->empty()) Fail(&gv, p + ".good_values", "must name at least one raw value");
      for (const toml::node& e : *arr) tag.good_values.push_back(Integer(e, p + ".good_values", -2147483648LL, 4294967295LL));
    } else {
      tag.unit = String(req("unit"), p + ".unit");
      if (tag.unit != want)
        Fail(t->get("unit"), p + ".unit",
             "role '" + role + "' is in \"" + want + "\", got \"" + tag.unit + "\" (values are not converted)");
      tag.min = Number(req("min"), p + ".min");
      tag.max = Number(req("max"), p + ".max");
      if (!(tag.min < tag.max))
        Fail(t->get("max"), p + ".max", "min must be below max (min " + std::to_string(tag.min) + ", max " +
                                            std::to_string(tag.max) + ")");
    }
    return tag;
  }

  TagMap Read() const {
    const toml::table doc = Parse();
    OnlyKeys(doc, "", {"connection", "tags"});
    TagMap map;
    map.origin = origin_;
    if (const toml::node* c = doc.get("connection")) {
      const toml::table* ct = c->as_table();
      if (!ct) Fail(c, "connection", std::string("expected a table, got ") + TypeName(*c));
      OnlyKeys(*ct, "connection.", {"timeout_s"});
      if (const toml::node* n = ct->get("timeout_s")) {
        map.connection.timeout_s = Number(*n, "connection.timeout_s");
        if (!(map.connection.timeout_s > 0.0 && map.connection.timeout_s <= 60.0))
          Fail(n, "connection.timeout_s", "must be in (0, 60] s");
      }
    }
    const toml::node* tn = doc.get("tags");
    if (!tn) Fail(1, "tags", "missing required table (one [tags.ROLE] per role: " + JoinList(RequiredRoles()) + ")");
    const toml::table* tags = tn->as_table();
    if (!tags) Fail(tn, "tags", std::string("expected a table, got ") + TypeName(*tn));
    for (auto&& [k, v] : *tags) {
      const std::string role(k.str());
      if (!IsRole(role))
        Fail(&v, "tags." + role,
             "unknown role (roles: " + JoinList(RequiredRoles()) + "; optional " + JoinList(OptionalRoles()) + ")");
      map.tags.emplace(role, ReadTag(role, v));
    }
    for (const auto& role : RequiredRoles())
      if (!map.tags.count(role)) Fail(static_cast<int>(tn->source().begin.line), "tags." + role, "missing required role");
    // Overlaps: same unit id and table, intersecting [address, address + count).
    std::vector<const Tag*> order;
    for (const auto& [role, tag] : map.tags) order.push_back(&tag);
    std::sort(order.begin(), order.end(), [](const Tag* a, const Tag* b) { return a->line < b->line; });
    for (std::size_t i = 0; i < order.size(); ++i)
      for (std::size_t j = 0; j < i; ++j) {
        const Tag& a = *order[j];
        const Tag& b = *order[i];
        if (a.unit_id != b.unit_id || a.table != b.table) continue;
        if (b.address < a.address + a.RegisterCount() && a.address < b.address + b.RegisterCount())
          Fail(b.line, "tags." + b.role + ".address",
               std::string("registers ") + std::to_string(b.address) + ".." +
                   std::to_string(b.address + b.RegisterCount() - 1) + " overlap those of role '" + a.role +
                   "' (line " + std::to_string(a.line) + ", unit " + std::to_string(a.unit_id) + ", " +
                   ToString(a.table) + " " + std::to_string(a.address) + ".." +
                   std::to_string(a.address + a.RegisterCount() - 1) + ")");
      }
    return map;
  }

 private:
  std::string origin_;
  std::string_view text_;
};

/// A TOML float: the shortest round-trip decimal, with a ".0" when it has
/// neither a point nor an exponent (so it stays a float).
std::string TomlNumber(double v) {
  std::string s;
  formats::AppendNumber(s, v);
  if (s.find_first_of(".eE") == std::string::npos) s += ".0";
  return s;
}

}  // namespace

TagMap ParseTagMapText(const std::string& text, const std::string& origin) { return Reader(origin, text).Read(); }

TagMap ParseTagMap(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ":0: cannot open the tag map");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ParseTagMapText(ss.str(), path);
}

std::string FormatTagMap(const TagMap& map) {
  std::ostringstream os;
  os << "# Tag map (docs/live.md \"Tag map\"): engineering value = raw * scale + offset.\n";
  os << "[connection]\ntimeout_s = " << TomlNumber(map.connection.timeout_s) << "\n";
  // Required roles first, then the optional ones, in the documented order.
  std::vector<std::string> roles = RequiredRoles();
  for (const auto& r : OptionalRoles()) roles.push_back(r);
  for (const auto& role : roles) {
    const Tag* t = map.Find(role);
    if (!t) continue;
    os << "\n[tags." << role << "]\n";
    os << "unit_id = " << t->unit_id << "\n";
    os << "table = \"" << ToString(t->table) << "\"\n";
    os << "address = " << t->address << "\n";
    os << "type = \"" << ToString(t->type) << "\"\n";
    os << "word_order = \"" << WordOrderName(t->word_order) << "\"\n";
    os << "byte_order = \"" << ByteOrderName(t->byte_order) << "\"\n";
    os << "scale = " << TomlNumber(t->scale) << "\n";
    os << "offset = " << TomlNumber(t->offset) << "\n";
    os << "unit = \"" << t->unit << "\"\n";
    if (role == "mode") {
      os << "good_values = [";
      for (std::size_t i = 0; i < t->good_values.size(); ++i) os << (i ? ", " : "") << t->good_values[i];
      os << "]\n";
    } else {
      os << "min = " << TomlNumber(t->min) << "\n";
      os << "max = " << TomlNumber(t->max) << "\n";
    }
  }
  return os.str();
}

}  // namespace hrsg::live
