// `cellrad sweep SCENE`: what accuracy costs in time. A reference solve, then a ladder of
// settings (patch size, tolerance, shadows, partitions), each solved in its own child process (so
// its peak memory is its own), compared with the reference by input face and by group, written
// as a CSV with the Pareto front of worst group power error against wall time marked.
#include "commands.h"
#include "progress.h"

#include <cellrad/export/atomic_file.h>
#include <cellrad/export/face_table.h>
#include <cellrad/pipeline/prepare.h>
#include <cellrad/solver/effects.h>
#include <cellrad/solver/residual.h>
#include <cellrad/solver/solve.h>

#include <tbb/global_control.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <csignal>
#include <memory>
#include <poll.h>
#include <optional>
#include <sstream>
#include <string>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>
#include <vector>

namespace fs = std::filesystem;

namespace cellrad::app {
namespace {

/// Above this many patches the reference is not a dense-size system any more: it is still the
/// exact-shadow solve on the finest mesh, but reported as "the finest setting" (issue 14).
/// Unit: patches. Reason: the dense N² coupling of 10⁴ patches is 800 MB, the most a test machine
/// holds; beyond it nothing checks the iterative reference against a direct solve.
constexpr std::size_t kDenseReferencePatches = 10'000;

/// The reference's stopping rule: unshot power / emitted power. Unit: 1. Reason: the ladder's
/// errors reach 1e-4 at best; 1e-7 leaves the reference's own iteration error 10³ below them.
constexpr double kReferenceTolerance = 1e-7;

/// A face darker than this fraction of the scene's area-weighted mean radiosity (in the
/// reference) is left out of the max-over-faces error (its relative error is noise over ~0);
/// it still counts in the L1 error. Unit: 1. Reason: a face in full shadow has B_ref ~ 1e-6 of
/// the mean, where any 1e-9 difference would read as 100 %.
constexpr double kDarkFaceFraction = 1e-3;

struct SweepArgs {
  std::string scene;
  UnitArgs units;
  std::string divisions = "0,10,20,40";  // patch size = diagonal / k; 0: whole faces
  std::string tolerances = "1e-2,1e-3,1e-4";
  std::string shadows = "ray,exact";
  std::string partitions = "1";
  std::string csv;
  int threads = 0;
  bool residual = true;
};

struct Setting {
  int division = 40;  // patch size = diagonal / division (0: whole faces)
  double tolerance = 1e-3;
  std::string shadows = "ray";
  int partitions = 1;
  [[nodiscard]] std::string label() const {
    char b[96];
    const std::string mesh = division ? "diag/" + std::to_string(division) : "faces";
    std::snprintf(b, sizeof b, "%s tol %.0e %s p%d", mesh.c_str(), tolerance, shadows.c_str(), partitions);
    return b;
  }
};

/// What one child process sends back: scalars, then per input face (index, radiosity, area),
/// then per group its absorbed power (band means).
struct Outcome {
  bool ok = false;
  std::string error;
  std::size_t patches = 0;
  double patch_size_m = 0;
  std::int64_t shots = 0;
  bool converged = false;
  double unshot = 0, prepare_s = 0, solve_s = 0, wall_s = 0, residual = -1, peak_mib = 0;
  std::vector<std::uint32_t> face;
  std::vector<double> face_b, face_area, group_w;
  std::vector<std::string> group_name;
};

Expected<std::vector<std::string>> split(const std::string& s, const char* option) {
  std::vector<std::string> out;
  std::stringstream in(s);
  std::string item;
  while (std::getline(in, item, ',')) {
    if (item.empty()) return bad_input("", 0, std::string(option) + ": empty entry in '" + s + "'");
    out.push_back(item);
  }
  if (out.empty() || s.back() == ',') return bad_input("", 0, std::string(option) + ": empty entry in '" + s + "'");
  return out;
}

template <class T>
Expected<std::vector<T>> numbers(const std::string& s, const char* option, double lo, double hi) {
  auto items = split(s, option);
  if (!items) return items.error();
  std::vector<T> out;
  for (const auto& it : *items) {
    double v = 0;
    try {
      std::size_t used = 0;
      v = std::stod(it, &used);
      if (used != it.size()) throw std::invalid_argument("");
    } catch (const std::exception&) {
      return bad_input("", 0, std::string(option) + ": '" + it + "' is not a number");
    }
    if (!(v >= lo && v <= hi) || (std::is_integral_v<T> && v != std::floor(v))) {
      char range[64];
      std::snprintf(range, sizeof range, "[%g, %g]", lo, hi);
      return bad_input("", 0, std::string(option) + ": " + it + " is outside " + range +
                                  (std::is_integral_v<T> ? " or not an integer" : ""));
    }
    out.push_back(static_cast<T>(v));
  }
  return out;
}

// The pipe protocol: raw bytes, written by the child, read by the parent of the same binary.
void put(std::string& b, const void* p, std::size_t n) { b.append(static_cast<const char*>(p), n); }
template <class T> void put(std::string& b, const T& v) { put(b, &v, sizeof v); }
template <class T> void put_vec(std::string& b, const std::vector<T>& v) {
  put(b, v.size());
  put(b, v.data(), v.size() * sizeof(T));
}
struct Reader {
  const std::string& b;
  std::size_t at = 0;
  bool good = true;
  template <class T> T get() {
    T v{};
    if (at + sizeof v > b.size()) { good = false; return v; }
    std::memcpy(&v, b.data() + at, sizeof v);
    at += sizeof v;
    return v;
  }
  template <class T> std::vector<T> get_vec() {
    const auto n = get<std::size_t>();
    if (!good || n > (b.size() - at) / sizeof(T)) { good = false; return {}; }
    std::vector<T> v(n);
    std::memcpy(v.data(), b.data() + at, n * sizeof(T));
    at += n * sizeof(T);
    return v;
  }
};

/// The child's work: prepare, analyse effects, solve, per-face table. Returns the message to send.
std::string run_setting(const SweepArgs& a, const Setting& st, bool with_residual) {
  std::string out;
  auto fail_msg = [&](const Error& e) {
    out.clear();
    put(out, std::uint8_t{0});
    out += e.to_string();
    return out;
  };
  std::optional<tbb::global_control> threads;
  if (a.threads > 0) threads.emplace(tbb::global_control::max_allowed_parallelism, a.threads);
  const auto t0 = std::chrono::steady_clock::now();
  pipeline::PrepareOptions po;
  a.units.apply(po.scale, po.scale_divisor);
  po.confine = a.units.confine;
  po.partitions = st.partitions;
  po.patch_size = st.division > 0 ? -1 : 0;
  po.patch_divisions = st.division;
  auto p = pipeline::prepare(a.scene, po);
  if (!p) return fail_msg(p.error());
  const double prepare_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const bool exact = st.shadows == "exact";
  solver::SolveOptions so;
  so.shooting.tolerance = st.tolerance;
  so.shooting.shadows = exact ? solver::Shadows::Exact : solver::Shadows::Ray;
  so.blocked.tolerance = st.tolerance;
  so.blocked.shadows = so.shooting.shadows;
  if (exact) so.blocked.visibility = solver::CellVisibility::Exact;
  auto effects = solver::analyse_effects(p->scene);
  if (!effects) return fail_msg(effects.error());
  if (solver::chosen_method(p->scene, so) == solver::Method::Standard) solver::apply_effects(*effects, so.shooting);
  const auto t1 = std::chrono::steady_clock::now();
  auto sol = solver::solve(p->scene, so);
  if (!sol) return fail_msg(sol.error());
  const double solve_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count() + effects->seconds;
  double residual = -1;
  if (with_residual) {
    auto r = solver::mean_residual(p->scene, *sol);
    if (!r) return fail_msg(r.error());
    residual = r->mean_residual;
  }
  auto table = exporting::face_table(p->input, p->scene, *sol);
  if (!table) return fail_msg(table.error());
  const double bands = 3.0;  // Solution::radiosity always has three (copies for grey)
  std::vector<std::uint32_t> face;
  std::vector<double> face_b, face_area, group_w;
  std::string names;
  for (const auto& f : table->faces) {
    face.push_back(f.index);
    face_b.push_back((f.radiosity[0] + f.radiosity[1] + f.radiosity[2]) / bands);
    face_area.push_back(f.area_m2);
  }
  for (const auto& g : table->groups) {
    group_w.push_back((g.absorbed_W[0] + g.absorbed_W[1] + g.absorbed_W[2]) / bands);
    names += g.name + '\n';
  }
  put(out, std::uint8_t{1});
  put(out, p->scene.size());
  put(out, p->mesh.patch_size_m);
  put(out, sol->shots);
  put(out, static_cast<std::uint8_t>(sol->converged));
  put(out, sol->unshot_fraction);
  put(out, prepare_s);
  put(out, solve_s);
  put(out, residual);
  put_vec(out, face);
  put_vec(out, face_b);
  put_vec(out, face_area);
  put_vec(out, group_w);
  put(out, names.size());
  out += names;
  return out;
}

/// How often the parent looks at the stop token while a child solves. Unit: ms. Reason: a Ctrl-C
/// should end the sweep at once to a person (0.1 s), and a poll per 0.1 s costs nothing.
constexpr int kStopPollMs = 100;

/// Runs one setting in a child process (fork: the parent never starts TBB, so the child may) and
/// reads its outcome from a pipe; its peak memory is the child's own (wait4's ru_maxrss). When
/// `stop` is set meanwhile (SIGINT / SIGTERM), the child is sent SIGTERM and the outcome is an error.
Outcome run_child(const SweepArgs& a, const Setting& st, bool with_residual, const std::atomic<int>& stop) {
  Outcome o;
  int fd[2];
  if (::pipe(fd) != 0) {
    o.error = std::string("sweep: pipe failed: ") + std::strerror(errno);
    return o;
  }
  const auto t0 = std::chrono::steady_clock::now();
  const pid_t pid = ::fork();
  if (pid < 0) {
    o.error = std::string("sweep: fork failed: ") + std::strerror(errno);
    ::close(fd[0]);
    ::close(fd[1]);
    return o;
  }
  if (pid == 0) {
    ::close(fd[0]);
    // The parent decides what a stop signal does; the child just ends (its result is not wanted).
    std::signal(SIGINT, SIG_DFL);
    std::signal(SIGTERM, SIG_DFL);
    std::string msg;
    try {
      msg = run_setting(a, st, with_residual);
    } catch (const std::exception& e) {
      msg.assign(1, '\0');
      msg += std::string("sweep child: ") + e.what();
    }
    std::size_t done = 0;
    while (done < msg.size()) {
      const ssize_t w = ::write(fd[1], msg.data() + done, msg.size() - done);
      if (w <= 0) ::_exit(3);
      done += static_cast<std::size_t>(w);
    }
    ::close(fd[1]);
    ::_exit(0);
  }
  ::close(fd[1]);
  std::string buf;
  char chunk[65536];
  bool killed = false;
  while (true) {
    if (!killed && stop.load() != 0) {
      ::kill(pid, SIGTERM);
      killed = true;
    }
    pollfd pfd{fd[0], POLLIN, 0};
    if (::poll(&pfd, 1, kStopPollMs) <= 0) continue;  // a timeout, or a signal (EINTR: look at the token)
    const ssize_t r = ::read(fd[0], chunk, sizeof chunk);
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) break;
    buf.append(chunk, static_cast<std::size_t>(r));
  }
  ::close(fd[0]);
  int status = 0;
  rusage ru{};
  while (::wait4(pid, &status, 0, &ru) < 0 && errno == EINTR) {}
  o.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  o.peak_mib = double(ru.ru_maxrss) / 1024.0;
  if (stop.load() != 0) {
    o.error = "stopped";
    return o;
  }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0 || buf.empty()) {
    o.error = "sweep: the solve of '" + st.label() + "' ended abnormally" +
              (WIFSIGNALED(status) ? " (signal " + std::to_string(WTERMSIG(status)) + ")" : std::string());
    return o;
  }
  Reader rd{buf};
  if (rd.get<std::uint8_t>() == 0) {
    o.error = buf.substr(1);
    return o;
  }
  o.patches = rd.get<std::size_t>();
  o.patch_size_m = rd.get<double>();
  o.shots = rd.get<std::int64_t>();
  o.converged = rd.get<std::uint8_t>() != 0;
  o.unshot = rd.get<double>();
  o.prepare_s = rd.get<double>();
  o.solve_s = rd.get<double>();
  o.residual = rd.get<double>();
  o.face = rd.get_vec<std::uint32_t>();
  o.face_b = rd.get_vec<double>();
  o.face_area = rd.get_vec<double>();
  o.group_w = rd.get_vec<double>();
  const auto n = rd.get<std::size_t>();
  if (!rd.good || rd.at + n != buf.size()) {
    o.error = "sweep: a malformed answer from the solve of '" + st.label() + "'";
    return o;
  }
  std::stringstream names(buf.substr(rd.at));
  for (std::string line; std::getline(names, line);) o.group_name.push_back(line);
  o.ok = o.face.size() == o.face_b.size() && o.face.size() == o.face_area.size() &&
         o.group_name.size() == o.group_w.size();
  if (!o.ok) o.error = "sweep: inconsistent arrays from the solve of '" + st.label() + "'";
  return o;
}

struct Errors {
  double face_l1 = 0, face_max = 0, group_max = 0;
};

/// Errors against the reference by input face (area-weighted relative L1 over faces, max
/// relative over faces not darker than kDarkFaceFraction of the mean) and by group (worst
/// relative absorbed power). Different meshes share their input faces and groups, not patches.
Errors errors(const Outcome& ref, const Outcome& o) {
  Errors e;
  double num = 0, den = 0, area = 0;
  std::vector<double> by_face;
  std::uint32_t faces = 0;
  for (auto f : ref.face) faces = std::max(faces, f + 1);
  by_face.assign(faces, std::nan(""));
  for (std::size_t k = 0; k < o.face.size(); ++k)
    if (o.face[k] < faces) by_face[o.face[k]] = o.face_b[k];
  for (std::size_t k = 0; k < ref.face.size(); ++k) {
    den += ref.face_area[k] * ref.face_b[k];
    area += ref.face_area[k];
  }
  const double mean = area > 0 ? den / area : 0;
  for (std::size_t k = 0; k < ref.face.size(); ++k) {
    const double b = by_face[ref.face[k]];
    const double d = std::isnan(b) ? ref.face_b[k] : std::abs(b - ref.face_b[k]);  // a face lost counts whole
    num += ref.face_area[k] * d;
    if (ref.face_b[k] > kDarkFaceFraction * mean) e.face_max = std::max(e.face_max, d / ref.face_b[k]);
  }
  e.face_l1 = den > 0 ? num / den : 0;
  for (std::size_t g = 0; g < ref.group_w.size(); ++g) {
    const auto it = std::find(o.group_name.begin(), o.group_name.end(), ref.group_name[g]);
    const double w = it == o.group_name.end() ? 0 : o.group_w[static_cast<std::size_t>(it - o.group_name.begin())];
    if (ref.group_w[g] > 0) e.group_max = std::max(e.group_max, std::abs(w - ref.group_w[g]) / ref.group_w[g]);
  }
  return e;
}

std::string num(double x) {
  char b[40];
  std::snprintf(b, sizeof b, "%.6g", x);
  return b;
}

int run(const SweepArgs& a) {
  auto divisions = numbers<int>(a.divisions, "--divisions", 0, 1000);
  if (!divisions) return fail(divisions.error());
  auto tolerances = numbers<double>(a.tolerances, "--tolerances", 1e-12, 0.5);
  if (!tolerances) return fail(tolerances.error());
  auto shadows = split(a.shadows, "--shadows");
  if (!shadows) return fail(shadows.error());
  for (const auto& s : *shadows)
    if (s != "ray" && s != "exact") return fail(bad_input("", 0, "--shadows: '" + s + "' is neither ray nor exact"));
  auto partitions = numbers<int>(a.partitions, "--partitions", 1, 4096);
  if (!partitions) return fail(partitions.error());
  const fs::path csv = a.csv.empty() ? fs::path("out") / (fs::path(a.scene).stem().string() + "_sweep.csv") : fs::path(a.csv);
  {
    std::vector<exporting::OutputTarget> outs{{csv, "--csv"}};
    if (auto st = prepare_outputs(outs, {&a.scene, 1}); !st) return fail(st.error());
    if (auto st = check_extension(csv, "--csv", {".csv"}); !st) return fail(st.error());
  }
  // The reference: exact shadows on the finest mesh of the ladder (whole faces if that is all).
  const int finest = *std::max_element(divisions->begin(), divisions->end());
  const Setting ref_setting{finest, kReferenceTolerance, "exact", 1};
  std::printf("cellrad sweep: %s\n  reference        %s ...\n", a.scene.c_str(), ref_setting.label().c_str());
  std::fflush(stdout);
  // SIGINT / SIGTERM: the running child is ended, nothing is written, the exit status is 128 + N.
  const std::atomic<int>& stop = install_stop_handlers();
  // `done` of `total` settings were solved (total 0: the reference was running).
  auto stopped = [&](std::size_t done, std::size_t total) {
    const int sig = stop.load();
    const std::string where = total == 0 ? "during the reference"
                                         : "after " + std::to_string(done) + " of " + std::to_string(total) + " settings";
    std::fprintf(stderr, "cellrad: sweep stopped by %s %s; %s not written\n", signal_name(sig).c_str(), where.c_str(),
                 csv.c_str());
    return stop_exit_code(sig);
  };
  const Outcome ref = run_child(a, ref_setting, false, stop);
  if (stop.load() != 0) return stopped(0, 0);
  if (!ref.ok) return fail(bad_input("", 0, ref.error));
  const bool dense_size = ref.patches <= kDenseReferencePatches;
  std::printf("  reference        %zu patches, %lld shots, %.2f s%s\n", ref.patches, static_cast<long long>(ref.shots),
              ref.wall_s,
              dense_size ? " (the discrete system the dense check solves; converged to 1e-7 of the emitted power)"
                         : " (above 10k patches: the sweep's finest setting, not a dense-size reference)");
  std::vector<Setting> ladder;
  for (const int d : *divisions)
    for (const double t : *tolerances)
      for (const auto& s : *shadows)
        for (const int p : *partitions) ladder.push_back({d, t, s, p});

  struct Row {
    Setting s;
    Outcome o;
    Errors e;
    bool pareto = false;
  };
  std::vector<Row> rows;
  std::printf("  %-34s %8s %9s %8s %9s %9s %9s %9s %10s\n", "setting", "patches", "wall [s]", "MiB", "shots",
              "face L1", "face max", "group P", "residual");
  for (const auto& st : ladder) {
    Outcome o = run_child(a, st, a.residual, stop);
    if (stop.load() != 0) return stopped(rows.size(), ladder.size());
    if (!o.ok) return fail(bad_input("", 0, o.error));
    const Errors e = errors(ref, o);
    std::printf("  %-34s %8zu %9.3f %8.1f %9lld %9.2e %9.2e %9.2e %10s\n", st.label().c_str(), o.patches, o.wall_s,
                o.peak_mib, static_cast<long long>(o.shots), e.face_l1, e.face_max, e.group_max,
                o.residual >= 0 ? num(o.residual).c_str() : "-");
    std::fflush(stdout);
    rows.push_back({st, std::move(o), e});
  }
  // Pareto front on (wall time, worst group power error): no other setting is both faster and
  // more accurate.
  for (auto& r : rows) {
    r.pareto = std::none_of(rows.begin(), rows.end(), [&](const Row& q) {
      return q.o.wall_s <= r.o.wall_s && q.e.group_max <= r.e.group_max &&
             (q.o.wall_s < r.o.wall_s || q.e.group_max < r.e.group_max);
    });
  }
  std::string t =
      "setting,division,patch_size_m,tolerance,shadows,partitions,patches,wall_s,prepare_s,solve_s,peak_rss_MiB,shots,"
      "converged,unshot_fraction,face_l1_error,face_max_error,group_power_max_error,mean_residual,pareto\n";
  for (const auto& r : rows)
    t += "\"" + r.s.label() + "\"," + std::to_string(r.s.division) + "," + num(r.o.patch_size_m) + "," +
         num(r.s.tolerance) + "," + r.s.shadows + "," + std::to_string(r.s.partitions) + "," +
         std::to_string(r.o.patches) + "," + num(r.o.wall_s) + "," + num(r.o.prepare_s) + "," + num(r.o.solve_s) + "," +
         num(r.o.peak_mib) + "," + std::to_string(r.o.shots) + "," + (r.o.converged ? "true" : "false") + "," +
         num(r.o.unshot) + "," + num(r.e.face_l1) + "," + num(r.e.face_max) + "," + num(r.e.group_max) + "," +
         (r.o.residual >= 0 ? num(r.o.residual) : "") + "," + (r.pareto ? "true" : "false") + "\n";
  t += "# reference: " + ref_setting.label() + ", " + std::to_string(ref.patches) + " patches, " + num(ref.wall_s) +
       " s" + (dense_size ? "" : " (above 10k patches: the finest setting, not a dense-size reference)") + "\n";
  if (auto st = exporting::write_text_atomically(csv, t); !st) return fail(st.error());
  std::printf("  Pareto front (worst group power vs wall time):\n");
  for (const auto& r : rows)
    if (r.pareto) std::printf("    %-34s %9.3f s  %9.2e\n", r.s.label().c_str(), r.o.wall_s, r.e.group_max);
  std::printf("  wrote            %s  (plot: python3 scripts/plot_sweep.py %s OUT.png)\n", csv.c_str(), csv.c_str());
  return kExitOk;
}

}  // namespace

Command add_sweep(CLI::App& app) {
  auto args = std::make_shared<SweepArgs>();
  auto* sub = app.add_subcommand(
      "sweep",
      "what accuracy costs: solve a ladder of settings (patch size, tolerance, shadows, partitions), each in its own "
      "process, against an exact-shadow reference on the finest mesh; errors by input face and group, wall time, "
      "peak memory, a CSV with the Pareto front");
  sub->add_option("scene", args->scene, "scene file (OBJ, OFF, PLY, STL or JSON)")->required();
  add_unit_options(*sub, args->units);
  sub->add_option("--divisions", args->divisions,
                  "patch sizes as the bounding-box diagonal / k, comma-separated; 0: whole faces (the finest is the "
                  "reference's mesh)")
      ->default_val("0,10,20,40");
  sub->add_option("--tolerances", args->tolerances, "stopping tolerances (unshot / emitted power), comma-separated")
      ->default_val("1e-2,1e-3,1e-4");
  sub->add_option("--shadows", args->shadows, "ray, exact or both, comma-separated")->default_val("ray,exact");
  sub->add_option("--partitions", args->partitions,
                  "cells, comma-separated (more than one: the blocked solver; with exact shadows, exact visibility)")
      ->default_val("1");
  sub->add_option("--csv", args->csv, "the table (default: out/<scene>_sweep.csv)");
  sub->add_option("--threads", args->threads, "worker threads of each solve (0: all cores)")->default_val(0)->check(CLI::NonNegativeNumber);
  sub->add_flag("!--no-residual", args->residual, "skip the mean residual of each setting (O(N^2) each)");
  return {sub, [args] { return run(*args); }};
}

}  // namespace cellrad::app
