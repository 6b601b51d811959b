// The CLI on long runs and people's habits: progress lines, a stop by SIGINT / SIGTERM, snapshot
// series, unknown commands, --version everywhere, output checks before the solve, MTL and units.
#include <boost/test/unit_test.hpp>

#include <nlohmann/json.hpp>
#include <vtkCellData.h>
#include <vtkDataArray.h>
#include <vtkNew.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkXMLPolyDataReader.h>

#include <cellrad/testing/cli.h>
#include <cellrad/testing/files.h>

#include <chrono>
#include <csignal>
#include <fcntl.h>
#include <filesystem>
#include <fstream>
#include <regex>
#include <string>
#include <sys/wait.h>
#include <unistd.h>
#include <vector>

namespace fs = std::filesystem;
using json = nlohmann::json;
using ::cellrad::testing::Run;
using ::cellrad::testing::slurp;

namespace {

const fs::path& dir() {
  static const fs::path d = ::cellrad::testing::scratch("progress_cli");
  return d;
}

Run run_cli(const std::string& args) { return ::cellrad::testing::run_cellrad(dir(), args); }

fs::path put(const std::string& name, const std::string& text) {
  std::ofstream(dir() / name, std::ios::binary) << text;
  return dir() / name;
}

std::string cornell() { return ::cellrad::testing::data("cornell_box.obj").string(); }

/// Runs cellrad with `args`, stderr into a pipe; once stderr holds a progress line ("cellrad:
/// shot"), sends `sig`, and `repeat` more times 20 ms apart (a second Ctrl-C while the state is
/// being written). Returns the exit status and all of stderr.
struct Stopped {
  int code = -1;
  bool signalled = false;  // the progress line came and the signal was sent
  std::string err;
};
/// Runs cellrad with `args` and sends `sig` once stderr shows `trigger` (empty: after 1.5 s).
Stopped run_and_signal(const std::vector<std::string>& args, int sig, int repeat = 0,
                       const std::string& trigger = "cellrad: shot") {
  int fds[2];
  BOOST_REQUIRE(::pipe(fds) == 0);
  const pid_t pid = ::fork();
  BOOST_REQUIRE(pid >= 0);
  if (pid == 0) {
    ::dup2(fds[1], STDERR_FILENO);
    ::close(fds[0]);
    ::close(fds[1]);
    const int devnull = ::open("/dev/null", O_WRONLY);
    ::dup2(devnull, STDOUT_FILENO);
    const char* exe = ::cellrad::testing::cellrad_exe();
    std::vector<char*> argv{const_cast<char*>(exe)};
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    ::execv(exe, argv.data());
    ::_exit(127);
  }
  ::close(fds[1]);
  Stopped r;
  if (trigger.empty()) {
    ::usleep(1500000);
    ::kill(pid, sig);
    r.signalled = true;
  }
  char buf[4096];
  ssize_t n;
  while ((n = ::read(fds[0], buf, sizeof buf)) > 0) {
    r.err.append(buf, static_cast<std::size_t>(n));
    if (!r.signalled && r.err.find(trigger) != std::string::npos) {
      ::kill(pid, sig);
      for (int k = 0; k < repeat; ++k) {
        ::usleep(20000);
        ::kill(pid, sig);
      }
      r.signalled = true;
    }
  }
  ::close(fds[0]);
  int st = 0;
  ::waitpid(pid, &st, 0);
  r.code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

vtkIdType cells_of(const fs::path& vtp) {
  vtkNew<vtkXMLPolyDataReader> rd;
  rd->SetFileName(vtp.c_str());
  rd->Update();
  return rd->GetOutput()->GetNumberOfCells();
}

/// Every point coordinate, then every value of the cell arrays `radiosity` and `irradiance`: what
/// two runs with different command lines (kept in the field data) must agree on bit for bit.
std::vector<double> geometry_and_radiosity(const fs::path& vtp) {
  vtkNew<vtkXMLPolyDataReader> rd;
  rd->SetFileName(vtp.c_str());
  rd->Update();
  vtkPolyData* pd = rd->GetOutput();
  std::vector<double> v;
  for (vtkIdType i = 0; i < pd->GetNumberOfPoints(); ++i) {
    double x[3];
    pd->GetPoint(i, x);
    v.insert(v.end(), x, x + 3);
  }
  for (const char* name : {"radiosity", "irradiance"}) {
    vtkDataArray* a = pd->GetCellData()->GetArray(name);
    BOOST_REQUIRE_MESSAGE(a != nullptr, name);
    for (vtkIdType i = 0; i < a->GetNumberOfTuples(); ++i)
      for (int c = 0; c < a->GetNumberOfComponents(); ++c) v.push_back(a->GetComponent(i, c));
  }
  BOOST_REQUIRE(!v.empty());
  return v;
}

/// The .pvd's (timestep, file) entries in order.
std::vector<std::pair<long long, std::string>> pvd_entries(const fs::path& pvd) {
  std::vector<std::pair<long long, std::string>> out;
  const std::string x = slurp(pvd);
  const std::regex ds("<DataSet timestep=\"([0-9]+)\" part=\"0\" file=\"([^\"]+)\"/>");
  for (std::sregex_iterator it(x.begin(), x.end(), ds), end; it != end; ++it)
    out.emplace_back(std::stoll((*it)[1]), (*it)[2]);
  return out;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(progress_cli)

BOOST_AUTO_TEST_CASE(a_stopped_sweep_exits_130_and_writes_no_table) {
  const fs::path csv = dir() / "stopped_sweep.csv";
  // The reference (diag/40, exact shadows, 1e-7) takes seconds: the signal comes during it.
  const auto t0 = std::chrono::steady_clock::now();
  const auto r = run_and_signal({"sweep", cornell(), "--divisions", "0,40", "--csv", csv.string()}, SIGINT, 0, "");
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  BOOST_TEST(r.code == 130, r.err);
  BOOST_TEST(r.err.find("sweep stopped by SIGINT") != std::string::npos, r.err);
  BOOST_TEST(!fs::exists(csv));
  BOOST_TEST(s < 10.0);  // the running solve was ended, not waited for
}

BOOST_AUTO_TEST_CASE(a_stop_signal_keeps_a_readable_result_marked_not_converged) {
  for (const int sig : {SIGINT, SIGTERM}) {
    const std::string name = sig == SIGINT ? "int" : "term";
    const fs::path vtp = dir() / ("stop_" + name + ".vtp"), report = dir() / ("stop_" + name + ".json");
    // Tolerance 0 never converges; max shots bounds the run if the signal went astray.
    const auto r = run_and_signal({"solve", cornell(), "-o", vtp.string(), "--tolerance", "0", "--max-shots", "3000000",
                                   "--progress", "always", "--progress-interval", "0.05", "--snapshot-every", "0.05"},
                                  // SIGINT: ten more, 20 ms apart (on a loaded machine a second
                                  // signal sent while the first is still pending merges with it)
                                  sig, sig == SIGINT ? 10 : 0);
    BOOST_TEST_INFO(r.err.substr(r.err.size() > 2000 ? r.err.size() - 2000 : 0));
    BOOST_REQUIRE(r.signalled);
    BOOST_TEST(r.code == 128 + sig);  // 130 for SIGINT, 143 for SIGTERM
    BOOST_TEST(r.err.find("stopped by " + std::string(sig == SIGINT ? "SIGINT" : "SIGTERM")) != std::string::npos);
    if (sig == SIGINT) BOOST_TEST(r.err.find("already stopping") != std::string::npos);  // the second one
    const auto j = json::parse(slurp(report));
    BOOST_TEST(j["converged"] == false);
    BOOST_TEST(j["stopped_by"] == (sig == SIGINT ? "SIGINT" : "SIGTERM"));
    BOOST_TEST(j["shots"].get<long long>() > 0);
    BOOST_TEST(j["shots"].get<long long>() < 3000000);
    BOOST_TEST(cells_of(vtp) == j["patches"].get<vtkIdType>());
    // The snapshot series ends with the state written at the stop.
    const auto e = pvd_entries(fs::path(vtp).replace_extension(".pvd"));
    BOOST_REQUIRE(!e.empty());
    BOOST_TEST(e.back().first == j["shots"].get<long long>());
    BOOST_TEST((slurp(dir() / e.back().second) == slurp(vtp)));
    for (const auto& p : fs::directory_iterator(dir()))
      BOOST_TEST(p.path().filename().string().find(".tmp.") == std::string::npos, p.path());
  }
  // A later run to the same output replaces the stopped one with a converged result, no stop mark.
  const fs::path vtp = dir() / "stop_int.vtp";
  const auto again = run_cli("solve " + cornell() + " -o " + vtp.string() + " -q");
  BOOST_REQUIRE(again.code == 0);
  const auto j = json::parse(slurp(fs::path(vtp).replace_extension(".json")));
  BOOST_TEST(j["converged"] == true);
  BOOST_TEST(!j.contains("stopped_by"));
}

BOOST_AUTO_TEST_CASE(snapshots_list_existing_files_in_order_and_end_with_the_output) {
  const fs::path vtp = dir() / "series.vtp";
  const auto r = run_cli("solve " + cornell() + " --patch-size 0.1 --snapshots 25 -q -o " + vtp.string());
  BOOST_TEST_INFO(r.err);
  BOOST_REQUIRE(r.code == 0);
  const auto j = json::parse(slurp(dir() / "series.json"));
  const long long shots = j["shots"];
  const auto e = pvd_entries(dir() / "series.pvd");
  BOOST_REQUIRE(e.size() >= 3u);
  BOOST_TEST(j["outputs"]["snapshots"].get<std::size_t>() == e.size());
  for (std::size_t k = 0; k < e.size(); ++k) {
    char name[32];
    std::snprintf(name, sizeof name, "series_%04zu.vtp", k + 1);
    BOOST_TEST(e[k].second == name);
    BOOST_TEST(fs::is_regular_file(dir() / e[k].second));
    if (k + 1 < e.size()) BOOST_TEST(e[k].first == 25 * static_cast<long long>(k + 1));
    if (k > 0) BOOST_TEST(e[k].first > e[k - 1].first);
  }
  BOOST_TEST(e.back().first == shots);
  BOOST_TEST((slurp(dir() / e.back().second) == slurp(vtp)));
  // Snapshots do not change the result: the same points and radiosity as a run without them, at
  // 1 and 2 threads (the bytes differ only in the field data's command line).
  for (const char* t : {"1", "2"}) {
    const fs::path plain = dir() / (std::string("plain") + t + ".vtp");
    BOOST_REQUIRE(run_cli("solve " + cornell() + " --patch-size 0.1 -q --threads " + t + " -o " + plain.string()).code == 0);
    BOOST_TEST((geometry_and_radiosity(plain) == geometry_and_radiosity(vtp)));  // bitwise
  }
}

BOOST_AUTO_TEST_CASE(progress_lines_on_a_pipe_unless_quiet) {
  const auto r = run_cli("solve " + cornell() + " --tolerance 1e-5 --progress-interval 0.001 -o " + (dir() / "p.vtp").string());
  BOOST_REQUIRE(r.code == 0);
  const std::regex line("cellrad: shot [0-9]+  unshot [0-9.e+-]+  [0-9.e+]+ shots/s  elapsed [0-9.e+]+ (s|min|h)  left "
                        "(unknown|~[0-9.e+]+ (s|min|h))\n");
  const auto lines = std::distance(std::sregex_iterator(r.err.begin(), r.err.end(), line), std::sregex_iterator());
  BOOST_TEST_INFO(r.err.substr(0, 2000));
  BOOST_TEST(lines >= 2);
  BOOST_TEST(r.err.find('\r') == std::string::npos);  // not a terminal: plain lines
  const auto q = run_cli("solve " + cornell() + " --tolerance 1e-5 --progress-interval 0.001 -q -o " + (dir() / "p.vtp").string());
  BOOST_REQUIRE(q.code == 0);
  BOOST_TEST(q.err.find("cellrad: shot") == std::string::npos);
  const auto n = run_cli("solve " + cornell() + " --tolerance 1e-5 --progress never --progress-interval 0.001 -o " + (dir() / "p.vtp").string());
  BOOST_TEST(n.err.find("cellrad: shot") == std::string::npos);
}

BOOST_AUTO_TEST_CASE(viewfactors_reports_columns_done) {
  const std::string args = "viewfactors " + cornell() + " --patch-size 0.1 --progress-interval 0.001 -o " +
                           (dir() / "vf.csv").string();
  const auto r = run_cli(args);
  BOOST_REQUIRE(r.code == 0);
  const std::regex line("cellrad: column ([0-9]+) of ([0-9]+) \\([0-9.e+]+ %\\)  elapsed [0-9.e+]+ (s|min|h)  left "
                        "~[0-9.e+]+ (s|min|h)\n");
  std::size_t lines = 0, last = 0;
  for (std::sregex_iterator it(r.err.begin(), r.err.end(), line), end; it != end; ++it, ++lines) {
    const std::size_t done = std::stoul((*it)[1]), total = std::stoul((*it)[2]);
    BOOST_TEST(done <= total);
    BOOST_TEST(done >= last);  // columns finished only grow
    last = done;
  }
  BOOST_TEST_INFO(r.err.substr(0, 1500));
  BOOST_TEST(lines >= 2u);
  BOOST_TEST(run_cli(args + " -q").err.find("cellrad: column") == std::string::npos);
}

BOOST_AUTO_TEST_CASE(unknown_commands_and_version_everywhere) {
  const auto r = run_cli("sovle x.obj");
  BOOST_TEST(r.code == 2);
  BOOST_TEST(r.err.find("unknown command 'sovle'; commands: solve, check, bench, viewfactors, render") != std::string::npos, r.err);
  for (const char* sub : {"", "solve", "check", "viewfactors", "bench", "bench partitions", "render", "sweep"}) {
    const auto v = run_cli(std::string(sub) + " --version");
    BOOST_TEST(v.code == 0, sub);
    BOOST_TEST(v.out.find("cellrad 0.1.0") != std::string::npos, sub);
  }
}

BOOST_AUTO_TEST_CASE(outputs_are_checked_before_the_solve) {
  const auto png = run_cli("solve " + cornell() + " -o " + (dir() / "x.png").string());
  BOOST_TEST(png.code == 2);
  BOOST_TEST(png.err.find("accepted: .vtp") != std::string::npos, png.err);
  BOOST_TEST(!fs::exists(dir() / "x.json"));
  BOOST_TEST(run_cli("viewfactors " + cornell() + " -o " + (dir() / "v.txt").string()).code == 2);  // not a matrix format
  BOOST_TEST(run_cli("check " + cornell() + " --vtk " + (dir() / "c.csv").string()).code == 2);
  // A missing folder is created (with a note) before the solve.
  const fs::path deep = dir() / "new" / "folder" / "c.vtp";
  const auto made = run_cli("solve " + cornell() + " --patch-size 0.2 -q -o " + deep.string());
  BOOST_REQUIRE(made.code == 0);
  BOOST_TEST(made.err.find("note: created the folder") != std::string::npos, made.err);
  BOOST_TEST(fs::is_regular_file(deep));
  // Numbers in messages: at most 6 significant digits.
  const auto tol = run_cli("solve " + cornell() + " --tolerance -1");
  BOOST_TEST(tol.code == 2);
  BOOST_TEST(tol.err.find("-1 is outside [0, 1)") != std::string::npos, tol.err);
  BOOST_TEST(tol.err.size() < 200u);
}

BOOST_AUTO_TEST_CASE(kd_of_one_warns_with_file_and_line_and_solves) {
  put("w1.mtl", "newmtl white\nKa 0.2 0.2 0.2\nKd 1 1 1\nnewmtl light\nKd 0.5 0.5 0.5\nKe 5 5 5\n");
  const auto obj = put("w1.obj", "mtllib w1.mtl\nv 0 0 0\nv 0 0 1\nv 1 0 1\nv 1 0 0\nv 0.4 1 0.4\nv 0.6 1 0.4\n"
                                 "v 0.6 1 0.6\nv 0.4 1 0.6\nusemtl white\nf 1 2 3 4\nusemtl light\nf 5 6 7 8\n");
  const auto r = run_cli("solve " + obj.string() + " -q -o " + (dir() / "w1.vtp").string());
  BOOST_TEST_INFO(r.err);
  BOOST_REQUIRE(r.code == 0);
  BOOST_TEST(r.err.find("w1.mtl:3: Kd 1 in material 'white'") != std::string::npos);
  BOOST_TEST(r.err.find("clamped to 0.99") != std::string::npos);
  BOOST_TEST(r.err.find("ignored 1 MTL statement") != std::string::npos);
  const auto j = json::parse(slurp(dir() / "w1.json"));
  BOOST_TEST(j["input_warnings"].size() == 2u);
}

BOOST_AUTO_TEST_CASE(millimetre_coordinates_warn_and_units_mm_gives_the_metre_result) {
  const std::string mtl = "newmtl white\nKd 0.7 0.7 0.7\nnewmtl light\nKd 0.5 0.5 0.5\nKe 5 5 5\n";
  put("u.mtl", mtl);
  const std::string faces = "usemtl white\nf 1 2 3 4\nusemtl light\nf 5 6 7 8\n";
  const auto m = put("metres.obj", "mtllib u.mtl\nv 0 0 0\nv 0 0 2.5\nv 3.2 0 2.5\nv 3.2 0 0\nv 1.1 2.7 1.1\n"
                                   "v 1.3 2.7 1.1\nv 1.3 2.7 1.3\nv 1.1 2.7 1.3\n" + faces);
  const auto mm = put("millimetres.obj", "mtllib u.mtl\nv 0 0 0\nv 0 0 2500\nv 3200 0 2500\nv 3200 0 0\nv 1100 2700 1100\n"
                                         "v 1300 2700 1100\nv 1300 2700 1300\nv 1100 2700 1300\n" + faces);
  const auto plain = run_cli("solve " + mm.string() + " -q -o " + (dir() / "mm_plain.vtp").string());
  BOOST_REQUIRE(plain.code == 0);
  BOOST_TEST(plain.err.find("use --units mm") != std::string::npos, plain.err);
  const auto ref = run_cli("solve " + m.string() + " -q -o " + (dir() / "m.vtp").string());
  BOOST_REQUIRE(ref.code == 0);
  BOOST_TEST(ref.err.find("--units") == std::string::npos);
  const auto fixed = run_cli("solve " + mm.string() + " --units mm -q -o " + (dir() / "mm.vtp").string());
  BOOST_REQUIRE(fixed.code == 0);
  BOOST_TEST(fixed.err.find("--units") == std::string::npos);
  // Whole mm / 1000: the metre scene's doubles, so the same points and radiosity bit for bit.
  BOOST_TEST((geometry_and_radiosity(dir() / "mm.vtp") == geometry_and_radiosity(dir() / "m.vtp")));
  BOOST_TEST((geometry_and_radiosity(dir() / "mm_plain.vtp") != geometry_and_radiosity(dir() / "m.vtp")));
  const auto j = json::parse(slurp(dir() / "mm.json"));
  BOOST_TEST(j["scale_m_per_unit"].get<double>() == 0.001);
  BOOST_TEST(j["units"] == "mm");
  // check takes the same options and says so too.
  const auto c = run_cli("check " + mm.string());
  BOOST_TEST(c.err.find("use --units mm") != std::string::npos);
  BOOST_TEST(run_cli("check " + mm.string() + " --units mm").err.find("--units") == std::string::npos);
}

BOOST_AUTO_TEST_CASE(check_says_when_solve_would_refuse) {
  put("dark.mtl", "newmtl grey\nKd 0.5 0.5 0.5\n");
  const auto obj = put("dark.obj", "mtllib dark.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl grey\nf 1 2 3\n");
  const auto r = run_cli("check " + obj.string() + " --report " + (dir() / "dark_check.json").string());
  BOOST_TEST(r.code == 0);  // the geometry is fine (viewfactors can use it)
  BOOST_TEST(r.out.find("solve would refuse it: no emitter") != std::string::npos, r.out);
  const auto j = json::parse(slurp(dir() / "dark_check.json"));
  BOOST_TEST(j["solve_would_refuse"] == true);
  BOOST_TEST(j["solve_refusal"].get<std::string>().find("no emitter") == 0u);
  BOOST_TEST(run_cli("solve " + obj.string()).code == 2);  // and solve does refuse
  const auto lit = run_cli("check " + cornell());
  BOOST_TEST(lit.out.find("the scene can be solved") != std::string::npos);
}

BOOST_AUTO_TEST_SUITE_END()
