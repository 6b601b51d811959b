// Outputs never destroy anything: an output naming an input, a device or the other output is
// refused before any work; a full disk leaves the previous output intact and no temporary file;
// temporaries of killed runs are removed. Each case is a reproduction from issue 16.
#include <boost/test/unit_test.hpp>

#include <cellrad/testing/cli.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <unistd.h>

namespace fs = std::filesystem;
using ::cellrad::testing::data;
using ::cellrad::testing::slurp;

namespace {

fs::path folder() {
  static const fs::path d = [] {
    auto p = fs::temp_directory_path() / ("cellrad_outputs_" + std::to_string(::getpid()));
    fs::create_directories(p);
    return p;
  }();
  return d;
}

/// A copy of the Cornell box (OBJ + MTL) in the scratch folder, so outputs can target it.
fs::path scene_copy() {
  const auto obj = folder() / "box.obj";
  if (!fs::exists(obj)) {
    auto text = slurp(data("cornell_box.obj"));
    fs::copy_file(data("cornell_box.mtl"), folder() / "cornell_box.mtl", fs::copy_options::overwrite_existing);
    std::ofstream(obj) << text;
  }
  return obj;
}

::cellrad::testing::Run run(const std::string& args) { return ::cellrad::testing::run_cellrad(folder(), args); }

std::size_t temporaries() {
  std::size_t n = 0;
  for (const auto& e : fs::directory_iterator(folder()))
    if (e.path().filename().string().find(".tmp.") != std::string::npos) ++n;
  return n;
}

const std::string kFast = " --patch-size 0.2 --tolerance 1e-2 -q";

}  // namespace

BOOST_AUTO_TEST_SUITE(output_safety)

BOOST_AUTO_TEST_CASE(outputs_onto_inputs_are_refused_and_the_inputs_kept) {
  const auto obj = scene_copy();
  const auto obj_before = slurp(obj), mtl_before = slurp(folder() / "cornell_box.mtl");
  for (const std::string target : {"box.obj", "cornell_box.mtl"}) {
    const auto r = run("solve " + obj.string() + " -o " + (folder() / target).string() + kFast);
    BOOST_TEST(r.code == 2, target << ": " << r.err);
    BOOST_TEST(r.err.find("input") != std::string::npos, r.err);
    const auto r2 = run("solve " + obj.string() + " -o " + (folder() / "a.vtp").string() + " --report " +
                        (folder() / target).string() + kFast);
    BOOST_TEST(r2.code == 2, target << ": " << r2.err);
    BOOST_TEST(r2.err.find("--report names an input") != std::string::npos, r2.err);
  }
  BOOST_TEST(slurp(obj) == obj_before);
  BOOST_TEST(slurp(folder() / "cornell_box.mtl") == mtl_before);
  // viewfactors and check refuse the same way.
  // (-o onto the .obj is refused for its extension before that: no matrix format is .obj.)
  const auto vf = run("viewfactors " + obj.string() + " -q -o " + (folder() / "vf.csv").string() + " --report " +
                      obj.string());
  BOOST_TEST(vf.code == 2);
  BOOST_TEST(vf.err.find("--report names an input") != std::string::npos, vf.err);
  const auto vf_o = run("viewfactors " + obj.string() + " -q -o " + obj.string());
  BOOST_TEST(vf_o.code == 2);
  BOOST_TEST(vf_o.err.find("'.obj' is none of them") != std::string::npos, vf_o.err);
  const auto ck = run("check " + obj.string() + " -q --report " + (folder() / "cornell_box.mtl").string());
  BOOST_TEST(ck.code == 2);
  BOOST_TEST(ck.err.find("--report names an input") != std::string::npos, ck.err);
  BOOST_TEST(slurp(obj) == obj_before);
  BOOST_TEST(slurp(folder() / "cornell_box.mtl") == mtl_before);
}

BOOST_AUTO_TEST_CASE(one_file_named_twice_is_refused) {
  const auto obj = scene_copy();
  const auto x = (folder() / "x.vtp").string();
  const auto r = run("solve " + obj.string() + " -o " + x + " --report " + x + kFast);
  BOOST_TEST(r.code == 2, r.err);
  BOOST_TEST(r.err.find("same file") != std::string::npos, r.err);
  // A second name of the same folder entry is caught too.
  const auto r2 = run("solve " + obj.string() + " -o " + x + " --report " + (folder() / "." / "x.vtp").string() + kFast);
  BOOST_TEST(r2.code == 2, r2.err);
}

BOOST_AUTO_TEST_CASE(devices_directories_and_links_are_never_replaced) {
  const auto obj = scene_copy();
  const auto dev = run("solve " + obj.string() + " -o /dev/null" + kFast);
  BOOST_TEST(dev.code == 2);
  BOOST_TEST(dev.err.find("names a device") != std::string::npos, dev.err);
  BOOST_TEST(fs::is_character_file("/dev/null"));
  const auto dir = run("solve " + obj.string() + " -o " + folder().string() + kFast);
  BOOST_TEST(dir.code == 2);
  BOOST_TEST(dir.err.find("names a directory") != std::string::npos, dir.err);
  const auto link = folder() / "link.vtp";
  fs::remove(link);
  fs::create_symlink(folder() / "elsewhere.vtp", link);
  const auto ln = run("solve " + obj.string() + " -o " + link.string() + kFast);
  BOOST_TEST(ln.code == 2);
  BOOST_TEST(ln.err.find("names a symbolic link") != std::string::npos, ln.err);
  // Two different, not yet existing outputs are not "the same file".
  BOOST_TEST(run("solve " + obj.string() + " -o " + (folder() / "new_a.vtp").string() + " --report " +
                 (folder() / "new_b.json").string() + kFast).code == 0);
  BOOST_TEST(fs::is_symlink(link));
}

BOOST_AUTO_TEST_CASE(a_full_disk_keeps_the_previous_output_and_leaves_no_temporary) {
  const auto obj = scene_copy();
  const auto vtp = folder() / "full.vtp", rep = folder() / "full.json";
  BOOST_REQUIRE(run("solve " + obj.string() + " -o " + vtp.string() + " --report " + rep.string() + kFast).code == 0);
  const auto vtp_before = slurp(vtp), rep_before = slurp(rep);
  BOOST_REQUIRE(vtp_before.size() > 1000);
  // Full at once, and full part-way through the .vtp.
  for (long long after : {0LL, 1000LL}) {
    const auto r = ::cellrad::testing::run_cellrad_disk_full_after(
        folder(), after, "solve " + obj.string() + " -o " + vtp.string() + " --report " + rep.string() + kFast);
    BOOST_TEST(r.code == 1, "after " << after << ": " << r.err);
    BOOST_TEST(r.err.find("No space left on device") != std::string::npos, r.err);
    BOOST_TEST(slurp(vtp) == vtp_before);
    BOOST_TEST(slurp(rep) == rep_before);
    BOOST_TEST(temporaries() == 0u);
  }
}

BOOST_AUTO_TEST_CASE(viewfactors_on_a_full_disk_says_why) {
  // `viewfactors -o F.npy` (the matrix writers' stdio path): the message gives the OS reason, not
  // only "cannot write", and the previous matrix stays whole.
  const auto obj = scene_copy();
  const auto npy = folder() / "full_vf.npy";
  const std::string args = "viewfactors " + obj.string() + " --ff-order 1 --dense -o " + npy.string() + " -q";
  BOOST_REQUIRE(run(args).code == 0);
  const auto before = slurp(npy);
  BOOST_REQUIRE(before.size() > 128);
  for (long long after : {0LL, 64LL}) {
    const auto r = ::cellrad::testing::run_cellrad_disk_full_after(folder(), after, args);
    BOOST_TEST(r.code == 1, "after " << after << ": " << r.err);
    BOOST_TEST(r.err.find("No space left on device") != std::string::npos, r.err);
    BOOST_TEST(r.err.find("full_vf.npy") != std::string::npos, r.err);
    BOOST_TEST(slurp(npy) == before);
    BOOST_TEST(temporaries() == 0u);
  }
}

BOOST_AUTO_TEST_CASE(temporaries_of_killed_runs_are_removed) {
  const auto obj = scene_copy();
  const auto vtp = folder() / "stale.vtp";
  // A pid far above any live process here (pid_max is at most 2^22).
  const auto stale = folder() / "stale.vtp.tmp.999999999";
  std::ofstream(stale) << "half a file";
  // One of a live process (this test) is left alone.
  const auto live = folder() / ("stale.vtp.tmp." + std::to_string(::getpid()));
  std::ofstream(live) << "being written";
  BOOST_REQUIRE(run("solve " + obj.string() + " -o " + vtp.string() + kFast).code == 0);
  BOOST_TEST(!fs::exists(stale));
  BOOST_TEST(fs::exists(live));
  fs::remove(live);
}

// The .vtp and its report are one result: a failure writing either keeps both previous files;
// a kill between the two renames is completed by the next cellrad write in that folder.
BOOST_AUTO_TEST_CASE(the_vtp_and_its_report_are_replaced_together) {
  const auto obj = scene_copy();
  const auto vtp = folder() / "pair.vtp", json = folder() / "pair.json";
  const std::string base = "solve " + obj.string() + " -o " + vtp.string() + " --patch-size 0.2 -q";
  BOOST_REQUIRE(run(base + " --max-shots 1").code == 0);  // the previous result: one shot
  const auto vtp_before = slurp(vtp), json_before = slurp(json);
  BOOST_REQUIRE(json_before.find("\"shots\": 1,") != std::string::npos);

  // Disk full on the report only: before, the new .vtp stayed beside the old report (exit 1).
  auto r = ::cellrad::testing::run_cellrad_seam(folder(), "CELLRAD_FAIL_WRITES_AFTER=0 CELLRAD_FAIL_WRITES_MATCHING=pair.json.tmp.",
                                               base + " --tolerance 1e-2");
  BOOST_TEST(r.code == 1, r.err);
  BOOST_TEST(r.err.find("No space left on device") != std::string::npos, r.err);
  BOOST_TEST(slurp(vtp) == vtp_before);
  BOOST_TEST(slurp(json) == json_before);
  BOOST_TEST(temporaries() == 0u);

  // Killed (SIGKILL) right after the first rename: the new .vtp is in place, the old report not yet.
  r = ::cellrad::testing::run_cellrad_seam(folder(), "CELLRAD_KILL_AFTER_RENAMES=1", base + " --tolerance 1e-2");
  BOOST_TEST((r.code == 137 || r.code == -1), "killed by SIGKILL: " << r.code);
  BOOST_TEST(slurp(vtp) != vtp_before);
  BOOST_TEST(slurp(json) == json_before);
  std::size_t journals = 0;
  for (const auto& e : fs::directory_iterator(folder()))
    journals += e.path().filename().string().rfind(".cellrad-commit.", 0) == 0;
  BOOST_TEST(journals == 1u);
  const auto vtp_killed = slurp(vtp);

  // The next write in the folder (here another output of another scene run) completes the commit:
  // the report of the killed run, which describes the .vtp now in place, not the one-shot report.
  r = run("check " + obj.string() + " --report " + (folder() / "other.json").string() + " -q");
  BOOST_TEST(r.code == 0, r.err);
  BOOST_TEST(slurp(vtp) == vtp_killed);
  const auto json_after = slurp(json);
  BOOST_TEST(json_after != json_before);
  BOOST_TEST(json_after.find("\"converged\": true") != std::string::npos);
  journals = 0;
  for (const auto& e : fs::directory_iterator(folder()))
    journals += e.path().filename().string().rfind(".cellrad-commit.", 0) == 0;
  BOOST_TEST(journals == 0u);
  BOOST_TEST(temporaries() == 0u);
}

// Memory limits the process runs under (ulimit -v here; a cgroup's memory.max is read the same
// way) size the row cache, and a cache the system cannot back degrades to rebuilding rows.
// AddressSanitizer reserves terabytes of address space, so the limits cannot apply under it.
// A file larger than the memory the process may use is refused with its size, not parsed from
// the part that fit (the OFF reader used to accept a truncated 604 MB file under --as=1100M).
BOOST_AUTO_TEST_CASE(a_file_too_large_for_the_memory_limit_is_refused_not_truncated) {
  if (const auto why = ::cellrad::testing::why_memory_cannot_be_limited(); !why.empty()) {
    BOOST_TEST_MESSAGE("skipped: " << why);
    return;
  }
  const auto off = folder() / "huge.off";
  std::ofstream(off) << "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
  fs::resize_file(off, 2ll << 30);  // sparse: 2 GiB by its size, garbage (zeros) after the mesh
  const auto r = ::cellrad::testing::run_cellrad_limited(folder(), 1ll << 30, "check " + off.string() + " -q");
  BOOST_TEST(r.code == 1, r.err);
  BOOST_TEST(r.err.find("out of memory: reading the file needs 2048 MiB") != std::string::npos, r.err);
  fs::remove(off);
}

BOOST_AUTO_TEST_CASE(the_row_cache_respects_the_process_memory_limit) {
  if (const auto why = ::cellrad::testing::why_memory_cannot_be_limited(); !why.empty()) {
    BOOST_TEST_MESSAGE("skipped: " << why);
    return;
  }
  // A closed unit cube lit from one face: 6912 patches at 0.06 m, 478 MB of rows when all cached.
  std::ofstream(folder() / "cube.mtl") << "newmtl wall\nKd 0.5 0.5 0.5\nnewmtl lamp\nKe 1 1 1\nKd 0.5 0.5 0.5\n";
  std::ofstream(folder() / "cube.obj")
      << "mtllib cube.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\nusemtl wall\n"
         "f 1 2 3\nf 1 3 4\nf 5 7 6\nf 5 8 7\nf 1 5 6\nf 1 6 2\nf 2 6 7\nf 2 7 3\nf 3 7 8\nf 3 8 4\nusemtl lamp\nf 4 8 5\nf 4 5 1\n";
  // One output path for every run (the .vtp records its command line), each result kept aside.
  const std::string solve = "solve " + (folder() / "cube.obj").string() + " -q --patch-size 0.06 -o " + (folder() / "cube.vtp").string();
  auto r = run(solve);
  BOOST_REQUIRE(r.code == 0);
  const auto free_vtp = slurp(folder() / "cube.vtp");
  // Under 1 GiB of address space the default budget is a quarter of it, not of the machine's RAM
  // (before: 6 GiB on this 24 GiB machine, and std::bad_alloc on a 12-triangle cube under 2 GiB).
  r = ::cellrad::testing::run_cellrad_limited(folder(), 1ll << 30, solve);
  BOOST_TEST(r.code == 0, r.err);
  BOOST_TEST(slurp(folder() / "cube.json").find("\"budget_MiB\": 256.0") != std::string::npos);
  BOOST_TEST(slurp(folder() / "cube.vtp") == free_vtp);
  // A budget far beyond the limit: rows that cannot be allocated are rebuilt, the same bytes as
  // the same command (the .vtp records it) without the limit, where every row fits.
  r = run(solve + " --cache-mb 100000");
  BOOST_REQUIRE(r.code == 0);
  BOOST_TEST(slurp(folder() / "cube.json").find("\"rows_not_stored\": 0") != std::string::npos);
  const auto all_rows_vtp = slurp(folder() / "cube.vtp");
  r = ::cellrad::testing::run_cellrad_limited(folder(), 550ll << 20, solve + " --cache-mb 100000");
  BOOST_TEST(r.code == 0, r.err);
  const auto report = slurp(folder() / "cube.json");
  BOOST_TEST(report.find("\"rows_not_stored\": 0") == std::string::npos);
  BOOST_TEST(report.find("\"converged\": true") != std::string::npos);
  BOOST_TEST(slurp(folder() / "cube.vtp") == all_rows_vtp);
}

BOOST_AUTO_TEST_CASE(numbers_that_would_silently_do_nothing_are_refused) {
  const auto obj = scene_copy();
  const auto out = " -q -o " + (folder() / "num.vtp").string();
  // --tolerance >= 1 shot nothing and said "converged"; NaN budgets turned the cache off.
  for (const std::string bad : {"--tolerance 2", "--tolerance 1", "--tolerance -1", "--tolerance nan", "--tolerance inf",
                                "--cache-mb nan", "--cache-mb 1e30", "--cache-mb -3", "--patch-size inf", "--patch-size nan"}) {
    const auto r = run("solve " + obj.string() + " " + bad + out);
    BOOST_TEST(r.code == 2, bad << ": exit " << r.code << " " << r.err);
    BOOST_TEST(r.err.size() < 400u, bad << ": a short message, got " << r.err.size() << " bytes");
  }
  BOOST_TEST(!fs::exists(folder() / "num.vtp"));
  BOOST_TEST(run("solve " + obj.string() + " --tolerance 0.5" + out).code == 0);
}

BOOST_AUTO_TEST_SUITE_END()
