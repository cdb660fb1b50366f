#include "libcommon/tool.hpp"

#include <CLI/CLI.hpp>

#include <cstring>
#include <iostream>
#include <new>
#include <sstream>

#include "libcommon/errors.hpp"
#include "libcommon/io.hpp"
#include "libcommon/log.hpp"
#include "libcommon/provenance.hpp"
#include "libcommon/version.hpp"

namespace lm {

// One row of the option table: kept so --help-table renders the same
// declarations that CLI11 parses (one declaration, two views).
struct OptionRow {
  std::string names, type, default_value, unit, help;
};

struct Tool::Impl {
  std::string name, summary, usage, description;
  CLI::App app;
  std::vector<OptionRow> rows;
  std::string version_text, epilogue;
  bool quiet = false, verbose = false;
  std::string report_path;

  Impl(std::string n, std::string s, std::string u, std::string d)
      : name(std::move(n)), summary(std::move(s)), usage(std::move(u)), description(std::move(d)),
        app(summary, name) {}

  std::string with_unit(const std::string& help, const std::string& unit) {
    return unit.empty() ? help : help + " [" + unit + "]";
  }
  void row(const std::string& names, const std::string& type, const std::string& def,
           const std::string& unit, const std::string& help) {
    rows.push_back({names, type, def, unit, help});
  }
};

namespace {
template <class T>
std::string to_text(const T& v) {
  std::ostringstream s;
  s << v;
  return s.str();
}
}  // namespace

Tool::Tool(std::string name, std::string summary, std::string usage, std::string description)
    : impl_(std::make_unique<Impl>(std::move(name), std::move(summary), std::move(usage),
                                   std::move(description))) {
  auto& app = impl_->app;
  // CLI11 2.1 generates its own "Usage:" line; ours, with the file arguments
  // spelled out, opens the footer.
  app.footer("\nSynopsis: " + impl_->usage + "\n" +
             (impl_->description.empty() ? std::string() : "\n" + impl_->description));
  app.get_formatter()->column_width(34);
  app.allow_windows_style_options(false);
  app.add_flag("-q,--quiet", impl_->quiet, "Print only errors");
  app.add_flag("-v,--verbose", impl_->verbose, "Print details of each step");
  app.add_option("--report", impl_->report_path, "Write a JSON report of the run to this file");
  impl_->row("-q, --quiet", "flag", "", "", "Print only errors");
  impl_->row("-v, --verbose", "flag", "", "", "Print details of each step");
  impl_->row("--report", "path", "", "", "Write a JSON report of the run to this file");
}

Tool::~Tool() = default;

void Tool::option(const std::string& names, double& value, const std::string& help,
                  const std::string& unit) {
  impl_->app.add_option(names, value, impl_->with_unit(help, unit))->capture_default_str();
  impl_->row(names, "number", to_text(value), unit, help);
}

void Tool::option(const std::string& names, int& value, const std::string& help,
                  const std::string& unit) {
  impl_->app.add_option(names, value, impl_->with_unit(help, unit))->capture_default_str();
  impl_->row(names, "integer", to_text(value), unit, help);
}

void Tool::option(const std::string& names, std::string& value, const std::string& help,
                  const std::string& unit) {
  auto* o = impl_->app.add_option(names, value, impl_->with_unit(help, unit));
  if (!value.empty()) o->capture_default_str();
  impl_->row(names, "text", value, unit, help);
}

void Tool::option(const std::string& names, std::vector<std::string>& values,
                  const std::string& help) {
  impl_->app.add_option(names, values, help)->take_all()->multi_option_policy(CLI::MultiOptionPolicy::TakeAll)->expected(1);
  impl_->row(names, "text, repeatable", "", "", help);
}

void Tool::ordered(const std::string& names, OrderedEvents& events, const std::string& value_kind,
                   const std::string& help) {
  const auto dashes = names.rfind("--");
  const std::string key = names.substr(dashes == std::string::npos ? 0 : dashes + 2);
  CLI::Option* o = nullptr;
  if (value_kind.empty()) {
    o = impl_->app.add_flag_callback(names, [&events, key]() { events.emplace_back(key, ""); }, help);
  } else {
    o = impl_->app.add_option_function<std::string>(
        names, [&events, key](const std::string& v) { events.emplace_back(key, v); }, help);
    o->allow_extra_args(false);
  }
  // Fire at each use, in order, rather than once after parsing.
  o->trigger_on_parse()->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  impl_->row(names, value_kind.empty() ? "flag, repeatable, in order" : value_kind + ", repeatable, in order",
             "", "", help);
}

void Tool::choice(const std::string& names, std::string& value,
                  const std::vector<std::string>& choices, const std::string& help) {
  impl_->app.add_option(names, value, help)->check(CLI::IsMember(choices))->capture_default_str();
  std::string list;
  for (const auto& c : choices) list += (list.empty() ? "" : "|") + c;
  impl_->row(names, list, value, "", help);
}

void Tool::flag(const std::string& names, bool& value, const std::string& help) {
  impl_->app.add_flag(names, value, help);
  impl_->row(names, "flag", "", "", help);
}

void Tool::positionals(const std::string& name, std::vector<std::string>& values,
                       const std::string& help, int min) {
  auto* o = impl_->app.add_option(name, values, help);
  if (min > 0) o->required()->expected(min, -1);
  impl_->row(name, "positional", "", "", help);
}

void Tool::add_version_text(const std::string& text) { impl_->version_text += text + "\n"; }

void Tool::add_epilogue(const std::string& text) {
  impl_->epilogue += "\n" + text;
}

int Tool::run(int argc, char** argv, const std::function<int(RunContext&)>& work) {
  auto& impl = *impl_;
  log::set_program(impl.name);
  install_output_cleanup_handlers();

  const std::string versions = impl.name + " (levelmesh) " + levelmesh_version() + "\n" +
                               dependency_versions() + impl.version_text;
  impl.app.set_version_flag("--version", versions);
  impl.app.footer(impl.app.get_footer() + impl.epilogue + "\n\n" + exit_code_table());

  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--help-table") == 0) {
      // A '|' inside a cell would end it: Markdown wants it escaped.
      auto cell = [](const std::string& text) {
        std::string out;
        for (char c : text) out += c == '|' ? std::string("\\|") : std::string(1, c);
        return out;
      };
      std::cout << "| option | type | default | unit | meaning |\n|---|---|---|---|---|\n";
      for (const auto& r : impl.rows)
        std::cout << "| `" << r.names << "` | " << cell(r.type) << " | " << cell(r.default_value) << " | "
                  << cell(r.unit) << " | " << cell(r.help) << " |\n";
      return 0;
    }
  }

  try {
    impl.app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) {  // --help or --version: to stdout, success
      impl.app.exit(e, std::cout, std::cerr);
      return 0;
    }
    log::error(std::string(e.what()) + "; see '" + impl.name + " --help'");
    return static_cast<int>(ExitCode::Usage);
  }
  if (impl.quiet && impl.verbose) {
    log::error("-q and -v contradict each other; give one of them");
    return static_cast<int>(ExitCode::Usage);
  }
  log::set_level(impl.quiet ? log::Level::Quiet
                            : impl.verbose ? log::Level::Verbose : log::Level::Normal);

  Report report;
  report["tool"] = impl.name;
  report["version"] = levelmesh_version();
  const std::string command_line = join_command_line(argc, argv);
  report["command_line"] = command_line;
  RunContext ctx{impl.name, command_line, report, impl.quiet, impl.verbose};

  log::Stopwatch clock;
  int code = 0;
  std::string error_text;
  try {
    code = work(ctx);
  } catch (const Error& e) {
    code = static_cast<int>(e.code());
    error_text = e.what();
  } catch (const std::bad_alloc&) {
    code = static_cast<int>(ExitCode::ResourceLimit);
    error_text = "out of memory; use a coarser voxel size or a machine with more memory";
  } catch (const std::exception& e) {
    code = static_cast<int>(ExitCode::Internal);
    error_text = std::string("internal error: ") + e.what() + "; please report this";
  }
  if (!error_text.empty()) log::error(error_text);

  if (!impl.report_path.empty() && log::rank() == 0) {  // one report per run, not per MPI rank
    report["exit_code"] = code;
    report["error"] = error_text;
    report["wall_seconds"] = clock.seconds();
    try {
      write_output_atomically(impl.report_path, report.dump(2) + "\n", false);
    } catch (const Error& e) {
      log::error(e.what());
      if (code == 0) code = static_cast<int>(e.code());
    }
  }
  return code;
}

Provenance run_provenance(const RunContext& ctx) {
  Provenance p;
  p.tool = ctx.tool;
  p.version = levelmesh_version();
  p.command_line = ctx.command_line;
  return p;
}

}  // namespace lm
