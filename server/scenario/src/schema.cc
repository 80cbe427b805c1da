// Rendering the schema's tables (schema.h) as Markdown, and keeping the
// marked regions of a Markdown file equal to them.
#include "servobench/server/scenario/schema.h"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace servobench::server::schema {
namespace {

std::string Num(double v) {
  std::ostringstream os;
  os << v;  // the same text as the reader's errors (yaml_reader.h Str)
  return os.str();
}

// A Markdown table cell: '|' would end the cell.
std::string Cell(std::string_view text) {
  std::string out;
  for (const char c : text) {
    if (c == '|') out += '\\';
    out += c;
  }
  return out;
}

std::string RangeText(const Field& f) {
  std::vector<std::string> parts;
  if (f.bounds) parts.push_back(f.bounds->Text());
  if (!f.values.empty()) {
    std::string values;
    for (const std::string_view v : f.values) {
      if (!values.empty()) values.append(", ");
      values.append("`").append(v).append("`");
    }
    parts.push_back(values);
  }
  if (!f.range.empty()) parts.emplace_back(f.range);
  std::string out;
  for (const std::string& p : parts) {
    if (!out.empty()) out.append("; ");
    out.append(p);
  }
  return out;
}

std::string OpenMarker(std::string_view name) { return "<!-- schema:" + std::string(name) + " -->"; }
std::string CloseMarker(std::string_view name) { return "<!-- /schema:" + std::string(name) + " -->"; }

// A marked region: [content_begin, content_end) lies between the two markers.
struct Region {
  std::string name;
  std::size_t content_begin = 0, content_end = 0;
};

Result<std::vector<Region>> FindRegions(const std::string& text) {
  static const std::string kOpen = "<!-- schema:";
  std::vector<Region> regions;
  for (std::size_t at = text.find(kOpen); at != std::string::npos; at = text.find(kOpen, at + 1)) {
    const std::size_t name_end = text.find(" -->", at);
    if (name_end == std::string::npos) return Error("unterminated marker at offset " + std::to_string(at));
    Region r;
    r.name = text.substr(at + kOpen.size(), name_end - at - kOpen.size());
    if (FindBlock(r.name) == nullptr) return Error("unknown schema block '" + r.name + "' in a marker");
    r.content_begin = name_end + 4;
    if (r.content_begin < text.size() && text[r.content_begin] == '\n') ++r.content_begin;
    r.content_end = text.find(CloseMarker(r.name), r.content_begin);
    if (r.content_end == std::string::npos) return Error("marker " + OpenMarker(r.name) + " is never closed");
    regions.push_back(std::move(r));
  }
  return regions;
}

}  // namespace

bool Bounds::Contains(double value) const {
  const bool above = lo_open ? value > lo : value >= lo;
  const bool below = hi_open ? value < hi : value <= hi;
  return above && below;
}

std::string Bounds::Text() const {
  const bool has_lo = std::isfinite(lo), has_hi = std::isfinite(hi);
  std::string out;
  if (has_lo && !has_hi) return out.append(lo_open ? "> " : ">= ").append(Num(lo));
  if (!has_lo && has_hi) return out.append(hi_open ? "< " : "<= ").append(Num(hi));
  if (!has_lo && !has_hi) return "finite";
  return out.append(lo_open ? "(" : "[").append(Num(lo)).append(", ").append(Num(hi)).append(hi_open ? ")" : "]");
}

const Field* Block::Find(std::string_view key) const {
  const auto it = std::find_if(fields.begin(), fields.end(), [&](const Field& f) { return f.key == key; });
  return it == fields.end() ? nullptr : &*it;
}

std::vector<std::string> Block::Keys() const {
  std::vector<std::string> keys;
  for (const Field& f : fields) keys.emplace_back(f.key);
  return keys;
}

const Block* FindBlock(std::string_view name) {
  for (const auto* list : {&SchemaBlocks(), &SuiteBlocks()})
    for (const Block* b : *list)
      if (b->name == name) return b;
  return nullptr;
}

std::string BlockMarkdown(const Block& block) {
  std::string out = "| key | type | unit | default | range | meaning |\n|---|---|---|---|---|---|\n";
  for (const Field& f : block.fields) {
    out += "| `" + std::string(f.key) + "` |";
    for (const std::string& cell : {Cell(f.type), Cell(f.unit), Cell(f.default_text), Cell(RangeText(f)), Cell(f.meaning)}) {
      if (!cell.empty()) out.append(" ").append(cell);
      out.append(" |");
    }
    out += "\n";
  }
  return out;
}

std::string SchemaMarkdown() {
  std::string out;
  for (const auto* list : {&SchemaBlocks(), &SuiteBlocks()}) {
    for (const Block* b : *list) {
      if (!out.empty()) out += "\n";
      out += "### `" + std::string(b->name) + "`\n\n" + BlockMarkdown(*b);
    }
  }
  return out;
}

Result<std::string> UpdateSchemaSections(const std::string& text) {
  Result<std::vector<Region>> regions = FindRegions(text);
  if (!regions) return regions.error();
  std::string out;
  std::size_t copied = 0;
  for (const Region& r : *regions) {
    out += text.substr(copied, r.content_begin - copied);
    out += BlockMarkdown(*FindBlock(r.name));
    copied = r.content_end;
  }
  out += text.substr(copied);
  return out;
}

std::vector<std::string> SchemaSectionDifferences(const std::string& text, const std::vector<const Block*>& blocks) {
  std::vector<std::string> out;
  Result<std::vector<Region>> regions = FindRegions(text);
  if (!regions) return {regions.error().message};
  for (const Block* b : blocks) {
    const auto it = std::find_if(regions->begin(), regions->end(), [&](const Region& r) { return r.name == b->name; });
    if (it == regions->end()) {
      out.push_back(std::string(b->name) + ": missing");
    } else if (text.substr(it->content_begin, it->content_end - it->content_begin) != BlockMarkdown(*b)) {
      out.push_back(std::string(b->name) + ": differs");
    }
  }
  return out;
}

}  // namespace servobench::server::schema
