// The schema's field tables (server/scenario/schema.h): they are what the
// loader reads against and what the documentation shows, so the two cannot
// drift apart.
#include "servobench/server/scenario/schema.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <set>
#include <string>

#include "servobench/server/scenario/scenario.h"
#include "test_paths.h"

namespace servobench::server::schema {
namespace {

std::string ReadSource(const std::string& relative) {
  std::ifstream in(servobench::testing::SourceDir() / relative);
  EXPECT_TRUE(in) << relative;
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

std::string Join(const std::vector<std::string>& items) {
  std::string out;
  for (const std::string& s : items) out += s + "\n";
  return out;
}

// Users read the README's tables, the loader reads the schema: the tables
// between the markers must be exactly `servobench schema`'s output.
// After changing a table: servobench schema --update scenarios/README.md
TEST(SchemaTest, ScenarioReadmeTablesAreTheSchema) {
  const std::vector<std::string> diff = SchemaSectionDifferences(ReadSource("scenarios/README.md"), SchemaBlocks());
  EXPECT_TRUE(diff.empty()) << Join(diff) << "regenerate: servobench schema --update scenarios/README.md";
}

TEST(SchemaTest, SuiteDocTablesAreTheSchema) {
  const std::vector<std::string> diff = SchemaSectionDifferences(ReadSource("docs/suite.md"), SuiteBlocks());
  EXPECT_TRUE(diff.empty()) << Join(diff) << "regenerate: servobench schema --update docs/suite.md";
}

// The check above must be able to fail: a stale region, a missing one and
// a wrong block name are each reported.
TEST(SchemaTest, SectionCheckReportsStaleMissingAndUnknownRegions) {
  const Block& world = *FindBlock("world");
  const std::string fresh = "text\n<!-- schema:world -->\n" + BlockMarkdown(world) + "<!-- /schema:world -->\nmore\n";
  EXPECT_TRUE(SchemaSectionDifferences(fresh, {&world}).empty());
  const std::string stale = "text\n<!-- schema:world -->\n| old |\n<!-- /schema:world -->\nmore\n";
  EXPECT_EQ(SchemaSectionDifferences(stale, {&world}), std::vector<std::string>{"world: differs"});
  EXPECT_EQ(SchemaSectionDifferences("no markers\n", {&world}), std::vector<std::string>{"world: missing"});
  ASSERT_FALSE(UpdateSchemaSections("<!-- schema:nosuch -->\n<!-- /schema:nosuch -->\n"));
  EXPECT_NE(UpdateSchemaSections("<!-- schema:nosuch -->\n").error().message.find("unknown schema block 'nosuch'"),
            std::string::npos);
  EXPECT_FALSE(UpdateSchemaSections("<!-- schema:world -->\n| never closed |\n"));
}

// --update rewrites the regions and nothing else (the prose around them stays).
TEST(SchemaTest, UpdateRewritesOnlyTheMarkedRegions) {
  const Block& world = *FindBlock("world");
  const Result<std::string> updated =
      UpdateSchemaSections("before\n<!-- schema:world -->\n| old |\n<!-- /schema:world -->\nafter\n");
  ASSERT_TRUE(updated) << updated.error().message;
  EXPECT_EQ(*updated, "before\n<!-- schema:world -->\n" + BlockMarkdown(world) + "<!-- /schema:world -->\nafter\n");
  const Result<std::string> again = UpdateSchemaSections(*updated);
  ASSERT_TRUE(again);
  EXPECT_EQ(*again, *updated);
}

TEST(SchemaTest, BoundsTextAndMembership) {
  EXPECT_EQ(Bounds::Positive().Text(), "> 0");
  EXPECT_EQ(Bounds::NonNegative().Text(), ">= 0");
  EXPECT_EQ(Bounds::Closed(-180, 180).Text(), "[-180, 180]");
  EXPECT_EQ((Bounds{0.0, 1.0, true, false}).Text(), "(0, 1]");
  EXPECT_FALSE(Bounds::Positive().Contains(0.0));
  EXPECT_TRUE(Bounds::NonNegative().Contains(0.0));
  EXPECT_TRUE(Bounds::Closed(-180, 180).Contains(180.0));
  EXPECT_FALSE(Bounds::Closed(-180, 180).Contains(180.5));
}

// Every block is documented in full: unique names and keys, a type and a
// meaning on every row, enum values only on enums.
TEST(SchemaTest, EveryFieldIsDescribed) {
  std::set<std::string> names;
  for (const auto* list : {&SchemaBlocks(), &SuiteBlocks()}) {
    for (const Block* b : *list) {
      EXPECT_TRUE(names.insert(std::string(b->name)).second) << "duplicate block " << b->name;
      std::set<std::string> keys;
      for (const Field& f : b->fields) {
        EXPECT_TRUE(keys.insert(std::string(f.key)).second) << b->name << "." << f.key << " twice";
        EXPECT_FALSE(f.type.empty()) << b->name << "." << f.key;
        EXPECT_FALSE(f.meaning.empty()) << b->name << "." << f.key;
        if (!f.values.empty()) {
          EXPECT_EQ(f.type, "enum") << b->name << "." << f.key;
        }
      }
    }
  }
}

// The loader's messages come from the tables: the unknown-key list is the
// block's keys, a bound's error quotes the bound, an enum's the values.
TEST(SchemaTest, LoaderErrorsQuoteTheTables) {
  const std::string base =
      "targets: [{side_m: 0.3, position_m: [1.3, 0, 1.5]}]\n"
      "mission: [{duration_s: 5}]\n"
      "vehicles: [{}]\n";
  auto error = [](const std::string& yaml) {
    const ScenarioLoad load = ParseScenario(yaml, std::nullopt);
    EXPECT_FALSE(load.scenario.has_value()) << yaml;
    return load.error;
  };
  std::string keys;
  for (const std::string& k : FindBlock("world")->Keys()) keys += (keys.empty() ? "" : ", ") + k;
  EXPECT_EQ(error(base + "world: {gravity: 9.81}\n"), "world.gravity: unknown key; accepted: " + keys);
  const Field& rate = *FindBlock("world")->Find("control_rate_hz");
  ASSERT_TRUE(rate.bounds);
  EXPECT_EQ(error(base + "world: {control_rate_hz: 0}\n"),
            "world.control_rate_hz: must be in " + rate.bounds->Text() + ", got 0");
  EXPECT_EQ(error("targets: [{type: circle, side_m: 0.3, position_m: [1.3, 0, 1.5]}]\n"
                  "mission: [{duration_s: 5}]\nvehicles: [{}]\n"),
            "targets[0].type: unknown value 'circle'; accepted: square, points");
  EXPECT_EQ(ParseScenario(base, std::nullopt).error, "");
}

}  // namespace
}  // namespace servobench::server::schema
