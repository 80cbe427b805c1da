// The schema of the YAML files scenario/ reads (scenarios, the Monte Carlo
// sections, model files), declared once: one table per map ("block"), one
// row per key with its type, unit, default, accepted range or values and a
// one-line meaning.
//
// The same table serves three readers:
//   - the YAML reader (yaml_reader.h): a map is read against its block, so a
//     key not in the table is an "unknown key" error listing the table's
//     keys, a reader that asks for an undeclared key is a programming error
//     (std::logic_error), and a field with `bounds` or `values` is checked
//     against them with the error text made from them;
//   - `servobench schema`, which prints the tables as Markdown;
//   - scenarios/README.md, whose field tables are that output between
//     `<!-- schema:BLOCK -->` / `<!-- /schema:BLOCK -->` markers (a test
//     checks they are equal; `servobench schema --update FILE` rewrites them).
//
// Ranges that a physics or controller struct's Validate() checks are written
// in `range` as text only: the struct is the one place that checks them, and
// its message is re-prefixed with the YAML path by the reader.
//
// Adding a block: declare a `const Block&` accessor in schema.cc next to the
// others, list it in SchemaBlocks(), read it with MapReader(node, path, block).
#pragma once

#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "servobench/common/result.h"

namespace servobench::server::schema {

// An interval [lo, hi] with either end open or infinite. The reader checks
// a number (or each element of a list) against it and fails with
// "must be > 0, got -1" / "must be in [0, 1], got 2".
struct Bounds {
  double lo = -std::numeric_limits<double>::infinity();
  double hi = std::numeric_limits<double>::infinity();
  bool lo_open = false;
  bool hi_open = false;

  [[nodiscard]] bool Contains(double value) const;
  // "> 0", ">= 0", "< 1", "[0, 1]", "(0, 1]", ...
  [[nodiscard]] std::string Text() const;

  static Bounds Positive() { return {0.0, std::numeric_limits<double>::infinity(), true, false}; }
  static Bounds NonNegative() { return {0.0, std::numeric_limits<double>::infinity(), false, false}; }
  static Bounds Closed(double lo, double hi) { return {lo, hi, false, false}; }
};

struct Field {
  std::string_view key = {};
  std::string_view type = {};          // number, integer, bool, string, enum, [3], map, list, ...
  std::string_view unit = {};          // px, m, deg, ... ("" when none)
  std::string_view default_text = {};  // "**required**" for a required field
  std::string_view range = {};         // accepted range as text, beyond bounds/values ("" when none)
  std::string_view meaning = {};       // one line
  std::optional<Bounds> bounds = {};   // checked by the reader
  std::vector<std::string_view> values = {};  // an enum's accepted names, checked by the reader
};

struct Block {
  std::string_view name;  // as in the error paths, with [i] for a list element: "vehicles[i].body"
  std::vector<Field> fields;

  // The field with this key, or nullptr.
  [[nodiscard]] const Field* Find(std::string_view key) const;
  [[nodiscard]] std::vector<std::string> Keys() const;
};

// The blocks of a scenario (and its Monte Carlo sections and model files),
// in the order scenarios/README.md documents them.
const std::vector<const Block*>& SchemaBlocks();
// The blocks of a suite file (`servobench suite`, docs/suite.md).
const std::vector<const Block*>& SuiteBlocks();
// A block of either list by name, or nullptr.
const Block* FindBlock(std::string_view name);

// The block's table as Markdown: | key | type | unit | default | range | meaning |,
// one row per field, ending in a newline. The range column joins `bounds`,
// `values` and `range`.
std::string BlockMarkdown(const Block& block);

// Every block of both lists as "### `NAME`" followed by its table (what
// `servobench schema` prints).
std::string SchemaMarkdown();

// `text` (a Markdown file) with every region between <!-- schema:NAME -->
// and <!-- /schema:NAME --> replaced by BlockMarkdown of that block. An
// unknown block name or an unclosed marker is an error.
Result<std::string> UpdateSchemaSections(const std::string& text);

// For each of `blocks` whose region in `text` is missing or differs from
// BlockMarkdown: "NAME: missing" / "NAME: differs" (empty: all equal).
std::vector<std::string> SchemaSectionDifferences(const std::string& text, const std::vector<const Block*>& blocks);

}  // namespace servobench::server::schema
