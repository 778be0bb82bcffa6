// l2f-export: a policy snapshot (policy.pb) as a self-contained C99 header for flight-controller
// firmware, or as JSON (export/include/l2f/export/export.hpp).
#include <CLI/CLI.hpp>

#include "l2f/cli.hpp"
#include "l2f/export/export.hpp"
#include "l2f/log.hpp"
#include "l2f/policy.hpp"

int main(int argc, char** argv) {
  CLI::App app{"l2f-export: writes a verified policy snapshot as a self-contained C99 header (weights, forward "
               "pass, observation layout, test vector and self-test) or as JSON"};
  std::string policy_path, format = "c-header", out_path;
  l2f::exporter::CHeaderOptions options;
  app.add_option("--policy", policy_path, "policy snapshot to export (policy.pb)")->required();
  app.add_option("--format", format, "c-header (C99 header) or json (Protobuf's JSON of the whole snapshot)")
      ->check(CLI::IsMember({"c-header", "json"}));
  app.add_option("--out", out_path, "file to write (replaced atomically)")->required();
  app.add_option("--prefix", options.prefix,
                 "c-header: prefix of every C name (<prefix>_act, PREFIX_OBSERVATION_SIZE, ...), a C identifier");
  L2F_CLI_PARSE(app, argc, argv);
  try {
    l2f::setup_logging("export");
    l2f::exporter::write_export(policy_path, l2f::exporter::parse_format(format), out_path, options);
    spdlog::info("wrote {} ({})", out_path, format);
    return l2f::cli::kSuccess;
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return l2f::cli::kRuntimeFailure;
  }
}
