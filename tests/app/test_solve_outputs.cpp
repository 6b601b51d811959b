// The solve's ParaView-facing outputs from the command line: provenance in the .vtp, the
// per-face table, the ParaView script, and `cellrad render`.
#include <boost/test/unit_test.hpp>

#include <nlohmann/json.hpp>

#include <cellrad/testing/cli.h>

#include <vtkFieldData.h>
#include <vtkImageData.h>
#include <vtkNew.h>
#include <vtkPNGReader.h>
#include <vtkPolyData.h>
#include <vtkStringArray.h>
#include <vtkXMLPolyDataReader.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

namespace fs = std::filesystem;
using ::cellrad::testing::Run;
using ::cellrad::testing::slurp;

namespace {

const fs::path& dir() {
  static const fs::path d = ::cellrad::testing::scratch("outputs");
  return d;
}

Run run_cli(const std::string& args) { return ::cellrad::testing::run_cellrad(dir(), args); }

std::string cornell() { return ::cellrad::testing::data("cornell_box.obj").string() + " --patch-size 0.15 --tolerance 1e-2"; }

std::string field_string(vtkPolyData* pd, const char* name) {
  auto* s = vtkStringArray::SafeDownCast(pd->GetFieldData()->GetAbstractArray(name));
  BOOST_REQUIRE_MESSAGE((s != nullptr && s->GetNumberOfValues() > 0), name);
  return s->GetValue(0);
}

}  // namespace

BOOST_AUTO_TEST_SUITE(solve_outputs)

BOOST_AUTO_TEST_CASE(solve_records_how_it_was_run_and_writes_the_face_table_and_paraview_script) {
  const auto vtp = dir() / "cb.vtp", faces = dir() / "cb_faces.csv";
  const auto r = run_cli("solve " + cornell() + " --crease-angle 45 -o " + vtp.string() + " --faces-output " + faces.string());
  BOOST_TEST_INFO(r.err);
  BOOST_REQUIRE(r.code == 0);
  const auto script = dir() / "cb.pvpython.py";
  BOOST_TEST(fs::exists(script));
  BOOST_TEST(fs::exists(faces));
  const auto j = nlohmann::json::parse(slurp(dir() / "cb.json"));
  BOOST_TEST(j["outputs"]["paraview_script"].get<std::string>() == script.string());
  BOOST_TEST(j["outputs"]["faces"].get<std::string>() == faces.string());

  vtkNew<vtkXMLPolyDataReader> reader;
  reader->SetFileName(vtp.c_str());
  reader->Update();
  auto* pd = reader->GetOutput();
  BOOST_REQUIRE(pd != nullptr);
  BOOST_TEST(field_string(pd, "command_line").find("--crease-angle 45") != std::string::npos);
  const auto version = run_cli("--version");
  BOOST_TEST(version.out.find(field_string(pd, "cellrad_version")) != std::string::npos);
  BOOST_TEST(pd->GetFieldData()->GetArray("crease_angle_deg")->GetComponent(0, 0) == 45.0);

  // The script runs (pvpython is not a build dependency: a stand-in paraview.simple records the
  // calls it gets) and opens the file beside it with the colouring it promises.
  if (std::system("command -v python3 > /dev/null 2>&1") != 0) return;
  const auto stub = dir() / "stub" / "paraview";
  fs::create_directories(stub);
  std::ofstream(stub / "__init__.py") << "";
  std::ofstream(stub / "simple.py") << R"(import json, os
LOG = open(os.environ['CALLS'], 'a')
class P:
    def __init__(self, *a, **k): self.__dict__['k'] = k
    def __getattr__(self, n): return P()
    def __setattr__(self, n, v): LOG.write(json.dumps(['set', n, v]) + '\n')
    def __call__(self, *a, **k): return P()
    def __getitem__(self, k): return P()
    def GetRange(self): return (2.0, 2.0)
def _rec(name):
    def f(*a, **k):
        LOG.write(json.dumps([name, [x for x in a if isinstance(x, (str, list, tuple))], k]) + '\n')
        return P()
    return f
for _n in ['XMLPolyDataReader', 'GetActiveViewOrCreate', 'Show', 'ColorBy', 'GetColorTransferFunction',
           'Render', 'SaveScreenshot', 'Interact']:
    globals()[_n] = _rec(_n)
)";
  auto run_script = [&](const std::string& args) {
    const auto calls = dir() / "calls.txt";
    fs::remove(calls);
    const auto cmd = "CALLS=" + calls.string() + " PYTHONPATH=" + (dir() / "stub").string() + " python3 " +
                     script.string() + " " + args + " > " + (dir() / "py.log").string() + " 2>&1";
    BOOST_TEST(std::system(cmd.c_str()) == 0, slurp(dir() / "py.log"));
    return slurp(calls);
  };
  const auto shown = run_script("");
  BOOST_TEST(shown.find("\"FileName\": [\"" + vtp.string() + "\"]") != std::string::npos, shown);
  BOOST_TEST(shown.find("[\"POINTS\", \"color\"]") != std::string::npos, shown);
  BOOST_TEST(shown.find("[\"set\", \"MapScalars\", 0]") != std::string::npos, shown);
  BOOST_TEST(shown.find("[\"Interact\"") != std::string::npos, shown);
  const auto saved = run_script("--luminance --png " + (dir() / "pv.png").string() + " --size 64x32");
  BOOST_TEST(saved.find("[\"POINTS\", \"luminance\"]") != std::string::npos, saved);
  BOOST_TEST(saved.find("[\"set\", \"UseLogScale\", 1]") != std::string::npos, saved);
  BOOST_TEST(saved.find("[\"SaveScreenshot\", [\"" + (dir() / "pv.png").string() + "\"], {\"ImageResolution\": [64, 32]}]") !=
                 std::string::npos, saved);
  BOOST_TEST(saved.find("Interact") == std::string::npos, saved);
}

BOOST_AUTO_TEST_CASE(bad_face_table_extension_or_crease_angle_is_refused_before_the_solve) {
  const auto vtp = dir() / "refused.vtp";
  const auto txt = run_cli("solve " + cornell() + " -o " + vtp.string() + " --faces-output " + (dir() / "f.txt").string());
  BOOST_TEST(txt.code == 2);
  BOOST_TEST(txt.err.find("--faces-output must end in .csv or .vtp") != std::string::npos, txt.err);
  BOOST_TEST(!fs::exists(vtp));
  for (const char* angle : {"200", "-1", "nan"}) {
    const auto r = run_cli("solve " + cornell() + " -o " + vtp.string() + " --crease-angle " + angle);
    BOOST_TEST(r.code == 2, angle);
    BOOST_TEST(!fs::exists(vtp));
  }
}

BOOST_AUTO_TEST_CASE(render_writes_a_png_of_the_requested_size) {
  const auto vtp = dir() / "to_render.vtp", png = dir() / "to_render.png";
  BOOST_REQUIRE(run_cli("solve " + cornell() + " -q -o " + vtp.string()).code == 0);
  const auto r = run_cli("render " + vtp.string() + " -o " + png.string() + " --size 200x100");
  BOOST_TEST_INFO(r.err);
  BOOST_REQUIRE(r.code == 0);
  vtkNew<vtkPNGReader> reader;
  reader->SetFileName(png.c_str());
  reader->Update();
  int dims[3];
  reader->GetOutput()->GetDimensions(dims);
  BOOST_TEST(dims[0] == 200);
  BOOST_TEST(dims[1] == 100);
  const auto* px = static_cast<const unsigned char*>(reader->GetOutput()->GetScalarPointer());
  const int comps = reader->GetOutput()->GetNumberOfScalarComponents();
  bool shows = false;
  for (int k = 0; k < dims[0] * dims[1] && !shows; ++k)
    for (int c = 0; c < 3; ++c) shows = shows || px[k * comps + c] != px[c];
  BOOST_TEST(shows);

  struct Bad {
    std::string args, says;
  };
  const Bad bad[] = {{vtp.string() + " -o " + (dir() / "x.png").string() + " --size 0x5", "--size"},
                     {vtp.string() + " -o " + (dir() / "x.png").string() + " --size 20", "--size"},
                     {vtp.string() + " -o " + (dir() / "x.jpg").string(), ".png"},
                     {(dir() / "nope.vtp").string() + " -o " + (dir() / "x.png").string(), "nope.vtp"},
                     {vtp.string() + " -o " + (dir() / "x.png").string() + " --color nope", "nope"},
                     {(dir() / "in.png").string() + " -o " + (dir() / "in.png").string(), "input"}};
  fs::copy_file(vtp, dir() / "in.png");
  for (const auto& b : bad) {
    const auto e = run_cli("render " + b.args);
    BOOST_TEST(e.code == 2, b.args);
    BOOST_TEST(e.err.find(b.says) != std::string::npos, e.err);
    BOOST_TEST(!fs::exists(dir() / "x.png"));
  }
}

BOOST_AUTO_TEST_SUITE_END()
