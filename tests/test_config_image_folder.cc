// Layout A: calib.xml read/write (bit-exact), its bad variants, numeric camera-folder order
// (0, 1, 2, 10 — not directory or string order), frame listing and timestamps.csv.
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>

#include <gtest/gtest.h>

#include "config/atomic_file.h"
#include "config/image_folder.h"
#include "tests/support/config_temp_dir.h"

namespace mct {
namespace {

using testing::ConfigTempDir;

const std::string kFixtures = std::string(MCT_SOURCE_DIR) + "/tests/data/config/";

Camera MakeCamera(CameraModel model, double fx) {
  Camera c;
  c.id = "cam";
  c.width = 640;
  c.height = 480;
  c.model = model;
  c.params = {fx,
              fx * 1.0001,
              320.123456789,
              239.87654321,
              -0.21234567891234,
              0.0512345,
              model == CameraModel::kPinholeRadTan ? 0.00123 : -0.0031,
              -0.00098765,
              0.0};
  if (model == CameraModel::kPinholeRadTan) c.params[8] = 0.0123456789;
  return c;
}

TEST(ConfigImageFolder, CalibXmlRoundTripIsBitExact) {
  ConfigTempDir dir;
  for (CameraModel model : {CameraModel::kPinholeRadTan, CameraModel::kFisheyeEquidistant}) {
    const Camera cam = MakeCamera(model, 612.3456789012345);
    ASSERT_TRUE(WriteCalibXml(dir.File("calib.xml"), cam).ok());
    auto r = ReadCalibXml(dir.File("calib.xml"), "cam7");
    ASSERT_TRUE(r.ok()) << r.error().message;
    EXPECT_EQ(r->id, "cam7");
    EXPECT_EQ(r->model, model);
    EXPECT_EQ(r->width, 640);
    EXPECT_EQ(r->height, 480);
    EXPECT_EQ(r->params, cam.params);
  }
}

TEST(ConfigImageFolder, AuthorsStyleCalibXml) {
  auto r = ReadCalibXml(kFixtures + "calib_radtan.xml", "cam0");
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->model, CameraModel::kPinholeRadTan);
  EXPECT_EQ(r->params, (Intrinsics{600.5, 601.25, 320, 240, -0.2, 0.05, 0.001, -0.001, 0}));
}

std::string CalibXml(const std::string& dist_rows_cols_data, const std::string& extra = "",
                     const std::string& k = "600. 0. 320. 0. 600. 240. 0. 0. 1.") {
  return "<?xml version=\"1.0\"?>\n<opencv_storage>\n<image_width>640</image_width>\n"
         "<image_height>480</image_height>\n<camera_matrix type_id=\"opencv-matrix\"><rows>3"
         "</rows><cols>3</cols><dt>d</dt><data>" +
         k + "</data></camera_matrix>\n<distortion_coefficients type_id=\"opencv-matrix\">" +
         dist_rows_cols_data + "</distortion_coefficients>\n" + extra + "</opencv_storage>\n";
}

TEST(ConfigImageFolder, CalibXmlVariantsAndErrors) {
  ConfigTempDir dir;
  auto read = [&](const std::string& name, const std::string& text) {
    return ReadCalibXml(dir.Write(name, text), "cam0");
  };
  // 8 coefficients with zero rational terms and 4 coefficients (k3 = 0) are radtan.
  auto r8 = read("r8.xml", CalibXml("<rows>1</rows><cols>8</cols><dt>d</dt><data>0.1 0.2 0.01 "
                                    "0.02 0.3 0. 0. 0.</data>"));
  ASSERT_TRUE(r8.ok()) << r8.error().message;
  EXPECT_EQ(r8->params, (Intrinsics{600, 600, 320, 240, 0.1, 0.2, 0.01, 0.02, 0.3}));
  auto r4 = read("r4.xml", CalibXml("<rows>4</rows><cols>1</cols><dt>d</dt><data>0.1 0.2 0.01 "
                                    "0.02</data>"));
  ASSERT_TRUE(r4.ok()) << r4.error().message;
  EXPECT_EQ(r4->model, CameraModel::kPinholeRadTan);
  EXPECT_EQ(r4->params[8], 0.0);
  auto fe = read("fe.xml", CalibXml("<rows>4</rows><cols>1</cols><dt>d</dt><data>0.1 0.2 0.01 "
                                    "0.02</data>",
                                    "<camera_model>fisheye-equidistant</camera_model>\n"));
  ASSERT_TRUE(fe.ok()) << fe.error().message;
  EXPECT_EQ(fe->model, CameraModel::kFisheyeEquidistant);

  struct Case {
    std::string name, text, expect;
  };
  const std::vector<Case> bad = {
      {"rational.xml",
       CalibXml(
           "<rows>1</rows><cols>8</cols><dt>d</dt><data>0.1 0.2 0.01 0.02 0.3 0.5 0. 0.</data>"),
       "distortion_coefficients[5] is non-zero"},
      {"three.xml", CalibXml("<rows>1</rows><cols>3</cols><dt>d</dt><data>0.1 0.2 0.3</data>"),
       "has 3 values"},
      {"fisheye5.xml",
       CalibXml("<rows>1</rows><cols>5</cols><dt>d</dt><data>0.1 0.2 0.3 0.4 0.5</data>",
                "<camera_model>fisheye-equidistant</camera_model>\n"),
       "fisheye-equidistant needs 4"},
      {"model.xml",
       CalibXml("<rows>1</rows><cols>4</cols><dt>d</dt><data>0 0 0 0</data>",
                "<camera_model>omni</camera_model>\n"),
       "unknown camera_model 'omni'"},
      {"skew.xml",
       CalibXml("<rows>1</rows><cols>5</cols><dt>d</dt><data>0 0 0 0 0</data>", "",
                "600. 2. 320. 0. 600. 240. 0. 0. 1."),
       "no skew"},
      {"focal.xml",
       CalibXml("<rows>1</rows><cols>5</cols><dt>d</dt><data>0 0 0 0 0</data>", "",
                "-600. 0. 320. 0. 600. 240. 0. 0. 1."),
       "focal"},
      // Declared sizes are checked before OpenCV allocates them (this asked for 80 GB).
      {"huge.xml",
       CalibXml("<rows>100000</rows><cols>100000</cols><dt>d</dt><data>0 0 0 0 0</data>"),
       "distortion_coefficients: has 100000x100000 entries, expected at most 16x16"},
      // Found by fuzz_calib_xml: OpenCV's YAML parser throws std::length_error, not
      // cv::Exception, on this (it ended the program).
      {"fuzz_length_error.xml",
       "%YAML:1.0\n"
       "---\n"
       "image_width: 640\n"
       "image_height: 480\n"
       "camera_matrix: !!opencv-matrix\n"
       "   rows: 3\n"
       "   cols: 3\n"
       "   :td d\n"
       "   data: [ 600.5, 0., 3ows: 3\n"
       "   cols: 3\n"
       "   dt: d\n"
       "   data: [ 600.5, 0., 320.,<?xml601.25, 240., 0., 0., 1. ]\n"
       "distortion_coefficients: !!opencv-matrix\n"
       "   rows: 1 -0.001, 0., 0., 0., 0. ]\n"
       "",
       "malformed calib.xml"},
      // Found by fuzz_calib_xml: a run of NUL bytes inside an attribute made OpenCV 4.6's XML
      // parser read address 0 (SEGV); any control byte is refused before OpenCV sees the text.
      {"fuzz_nul_run.xml",
       "<?xml version=\"1.0\"?>\n<opencv_storage>\n<image_width>640</image_width>\n"
       "<image_height>480</image_height>\n<camera_matrix type_id=" +
           std::string(74, '\0') +
           "\"opencv-matrix\">\n  <rows>3</rows>\n  <cols>6</cols>\n  <dt>d</dt>\n  <data>\n"
           "    6.005e+02 0. 3.2e+02 0.\n    6.0125e+02 2.4e+02 0. 0. 1.</data></camera_matrix>\n"
           "<distortion_coefficients type_id=\"opencv-matrix\">\n  <rows>_mv_storage>\n",
       "5: malformed calib.xml: control character 0x00"},
      {"escape.xml", "<?xml version=\"1.0\"?>\n<opencv_storage>\x1b[2J\n</opencv_storage>\n",
       "2: malformed calib.xml: control character 0x1b"},
      {"no_k.xml",
       "<?xml version=\"1.0\"?>\n<opencv_storage>\n<image_width>640</image_width>\n"
       "<image_height>480</image_height>\n</opencv_storage>\n",
       "camera_matrix must be a 3x3"},
      {"no_size.xml", "<?xml version=\"1.0\"?>\n<opencv_storage>\n</opencv_storage>\n",
       "image_width"},
      {"garbage.xml", "<?xml version=\"1.0\"?>\n<opencv_storage>\n<image_width>640</oops>\n",
       "malformed calib.xml"},
  };
  for (const auto& c : bad) {
    auto r = read(c.name, c.text);
    ASSERT_FALSE(r.ok()) << c.name;
    const std::string& msg = r.error().message;
    EXPECT_EQ(msg.rfind(dir.File(c.name), 0), 0u) << msg;
    EXPECT_NE(msg.find(c.expect), std::string::npos) << c.name << ": " << msg;
  }
  auto missing = ReadCalibXml(dir.File("nope/calib.xml"), "cam0");
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.error().message.find("nope/calib.xml"), std::string::npos);
}

// Hostile calib.xml: every malformed or wrong file gives one line "FILE: what", never OpenCV's
// own exception or assertion text, never a crash.
TEST(ConfigImageFolder, CalibXmlHostileInputsGiveOneLineErrors) {
  ConfigTempDir dir;
  const std::string d5 = "<rows>1</rows><cols>5</cols><dt>d</dt><data>0 0 0 0 0</data>";
  auto matrix = [](const std::string& node, const std::string& body) {
    return "<?xml version=\"1.0\"?>\n<opencv_storage>\n<image_width>640</image_width>\n"
           "<image_height>480</image_height>\n<" +
           node + ">" + body + "</" + node + ">\n</opencv_storage>\n";
  };
  const std::string k_ok =
      "<camera_matrix type_id=\"opencv-matrix\"><rows>3</rows><cols>3</cols><dt>d</dt><data>600. "
      "0. 320. 0. 600. 240. 0. 0. 1.</data></camera_matrix>";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"empty.xml", ""},
      {"binary.xml", std::string("\x89PNG\r\n\x1a\n\0\0\0\rIHDR", 16)},
      {"truncated.xml", CalibXml(d5).substr(0, 200)},
      {"yaml_garbage.xml", "%YAML:1.0\ncamera_matrix: [1, 2\n"},
      // Found by fuzz_calib_xml: OpenCV 4.6's YAML parser never returned on this (a fuzzer
      // timeout); YAML is refused before OpenCV sees it.
      {"yaml_hang.xml", std::string("%YAML:1.0\n---e_height: 480\ncam-ra_matrix: !!opencv-matrix\n"
                                    "   rows: 3\n\n   d") +
                            std::string(22, '\x85') + "0"},
      // Found by fuzz_calib_xml: OpenCV 4.6's XML parser dereferences null on this (SEGV); the
      // parse runs in a child process, so this test process lives to check the message.
      {"xml_segv.xml", "<?xml version="},
      {"yaml_valid.xml",
       "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\ncamera_matrix: !!opencv-matrix\n"
       "   rows: 3\n   cols: 3\n   dt: d\n   data: [600., 0., 320., 0., 600., 240., 0., 0., 1.]\n"},
      {"json_garbage.xml", "{\"image_width\": 640, \"camera_matrix\": {\"rows\": 3"},
      {"k_scalar.xml", matrix("camera_matrix", "5")},
      {"k_string.xml", matrix("camera_matrix", "\"hello\"")},
      {"k_count.xml", matrix("camera_matrix", "") + "<camera_matrix type_id=\"opencv-matrix\">"},
      {"k_short_data.xml", CalibXml(d5, "", "600. 0. 320. 0.")},
      {"k_words.xml", CalibXml(d5, "", "a b c d e f g h i")},
      {"k_nan.xml", CalibXml(d5, "", "nan 0. 320. 0. 600. 240. 0. 0. 1.")},
      {"k_inf.xml", CalibXml(d5, "", "600. 0. 1e400 0. 600. 240. 0. 0. 1.")},
      {"k_type.xml",
       "<?xml version=\"1.0\"?>\n<opencv_storage>\n<image_width>640</image_width>\n"
       "<image_height>480</image_height>\n<camera_matrix type_id=\"opencv-matrix\"><rows>3</rows>"
       "<cols>3</cols><dt>q</dt><data>1 2 3 4 5 6 7 8 9</data></camera_matrix>\n"
       "</opencv_storage>\n"},
      {"k_channels.xml",
       "<?xml version=\"1.0\"?>\n<opencv_storage>\n<image_width>640</image_width>\n"
       "<image_height>480</image_height>\n<camera_matrix type_id=\"opencv-matrix\"><rows>1</rows>"
       "<cols>3</cols><dt>3d</dt><data>1 2 3 4 5 6 7 8 9</data></camera_matrix>\n"
       "</opencv_storage>\n"},
      {"k_negative_rows.xml",
       "<?xml version=\"1.0\"?>\n<opencv_storage>\n<camera_matrix type_id=\"opencv-matrix\">"
       "<rows>-3</rows><cols>3</cols><dt>d</dt><data>1 2 3</data></camera_matrix>\n"
       "</opencv_storage>\n"},
      {"d_string.xml",
       "<?xml version=\"1.0\"?>\n<opencv_storage>\n<image_width>640</image_width>\n"
       "<image_height>480</image_height>\n" +
           k_ok +
           "\n<distortion_coefficients>\"none\"</distortion_coefficients>\n"
           "</opencv_storage>\n"},
      {"d_nan.xml", CalibXml("<rows>1</rows><cols>5</cols><dt>d</dt><data>nan 0 0 0 0</data>")},
      {"size_negative.xml",
       [&] {
         std::string t = CalibXml(d5);
         return t.replace(t.find("640"), 3, "-640");
       }()},
      {"size_huge.xml",
       [&] {
         std::string t = CalibXml(d5);
         return t.replace(t.find("640"), 3, "99999999999");
       }()},
      {"size_string.xml",
       [&] {
         std::string t = CalibXml(d5);
         return t.replace(t.find("640"), 3, "\"wide\"");
       }()},
      {"model_number.xml", CalibXml(d5, "<camera_model>3</camera_model>\n")},
  };
  for (const auto& [name, text] : cases) {
    const std::string path = dir.Write(name, text);
    auto r = ReadCalibXml(path, "cam0");
    ASSERT_FALSE(r.ok()) << name;
    const std::string& msg = r.error().message;
    EXPECT_EQ(msg.rfind(path + ":", 0), 0u) << name << ": " << msg;  // "FILE: " or "FILE:LINE: "
    EXPECT_EQ(msg.find('\n'), std::string::npos) << name << ": " << msg;
    for (const char* opencv : {"OpenCV(", "in function", "error: (", ".cpp", "Assertion"})
      EXPECT_EQ(msg.find(opencv), std::string::npos) << name << ": " << msg;
    if (name.rfind("yaml_", 0) == 0) {
      EXPECT_NE(msg.find("not an XML FileStorage"), std::string::npos) << name << ": " << msg;
    }
  }
}

// Not a regular file: a directory, a FIFO and /dev/zero are refused at once (never a hang or OOM).
TEST(ConfigImageFolder, CalibXmlAndTimestampsMustBeRegularFiles) {
  ConfigTempDir dir;
  std::filesystem::create_directories(dir.File("calib_dir.xml"));
  ASSERT_EQ(::mkfifo(dir.File("calib_fifo.xml").c_str(), 0600), 0);
  for (const std::string& path :
       {dir.File("calib_dir.xml"), dir.File("calib_fifo.xml"), std::string("/dev/zero")}) {
    auto r = ReadCalibXml(path, "cam0");
    ASSERT_FALSE(r.ok()) << path;
    EXPECT_NE(r.error().message.find("not a regular file"), std::string::npos) << r.error().message;
  }
  // A layout-A folder whose timestamps.csv is a FIFO, then /dev/zero.
  std::filesystem::create_directories(dir.File("0"));
  ASSERT_TRUE(
      WriteCalibXml(dir.File("0/calib.xml"), MakeCamera(CameraModel::kPinholeRadTan, 500)).ok());
  ASSERT_EQ(::mkfifo(dir.File("timestamps.csv").c_str(), 0600), 0);
  auto f = ReadImageFolder(dir.path());
  ASSERT_FALSE(f.ok());
  EXPECT_NE(f.error().message.find("timestamps.csv': is a FIFO"), std::string::npos)
      << f.error().message;
  std::filesystem::remove(dir.File("timestamps.csv"));
  ASSERT_EQ(::symlink("/dev/zero", dir.File("timestamps.csv").c_str()), 0);
  f = ReadImageFolder(dir.path());
  ASSERT_FALSE(f.ok());
  EXPECT_NE(f.error().message.find("character device"), std::string::npos) << f.error().message;
  // calib.xml itself a directory inside a camera folder.
  std::filesystem::remove(dir.File("timestamps.csv"));
  std::filesystem::remove(dir.File("0/calib.xml"));
  std::filesystem::create_directories(dir.File("0/calib.xml"));
  f = ReadImageFolder(dir.path());
  ASSERT_FALSE(f.ok());
  EXPECT_NE(f.error().message.find("is a directory"), std::string::npos) << f.error().message;
}

TEST(ConfigImageFolder, CameraFoldersSortNumerically) {
  ConfigTempDir dir;
  // Created in an order that is neither numeric nor lexicographic; "10" < "2" as strings.
  for (int k : {10, 2, 0, 1}) {
    const std::string sub = dir.path() + "/" + std::to_string(k);
    std::filesystem::create_directories(sub);
    ASSERT_TRUE(
        WriteCalibXml(sub + "/calib.xml", MakeCamera(CameraModel::kPinholeRadTan, 500 + k)).ok());
    for (int n : {k, 2, 10, 100})
      dir.Write(std::to_string(k) + "/" + std::to_string(n) + ".png", "");
  }
  dir.Write("1/notes.txt", "not a frame");
  dir.Write("1/preview.png", "not a frame");
  dir.Write("README", "ignored");
  std::filesystem::create_directories(dir.path() + "/calib_extra");  // not a camera folder
  dir.Write("timestamps.csv", "frame,t_ns\n0,100\n2,200\n10,1000\n100,10000\n");
  auto r = ReadImageFolder(dir.path());
  ASSERT_TRUE(r.ok()) << r.error().message;
  ASSERT_EQ(r->cameras.size(), 4u);
  const int want[4] = {0, 1, 2, 10};
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(r->cameras[i].index, want[i]);
    EXPECT_EQ(r->cameras[i].camera.id, "cam" + std::to_string(want[i]));
    EXPECT_EQ(r->cameras[i].camera.fx(), 500 + want[i]);  // intrinsics follow their folder
  }
  EXPECT_EQ(r->frame_numbers, (std::vector<int64_t>{0, 1, 2, 10, 100}));
  ASSERT_EQ(r->cameras[1].frames.size(), 4u);  // 1, 2, 10, 100; not preview.png
  EXPECT_EQ(r->cameras[1].frames.begin()->first, 1);
  EXPECT_EQ(r->cameras[1].frames.at(10), dir.path() + "/1/10.png");
  EXPECT_EQ(r->t_ns.at(10), 1000);
  EXPECT_EQ(r->t_ns.size(), 4u);
}

TEST(ConfigImageFolder, FolderErrors) {
  ConfigTempDir dir;
  auto r = ReadImageFolder(dir.path());
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("no camera folders"), std::string::npos);
  std::filesystem::create_directories(dir.path() + "/0");
  r = ReadImageFolder(dir.path());  // no calib.xml
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find(dir.path() + "/0/calib.xml"), std::string::npos)
      << r.error().message;
  ASSERT_TRUE(
      WriteCalibXml(dir.path() + "/0/calib.xml", MakeCamera(CameraModel::kPinholeRadTan, 500))
          .ok());
  dir.Write("timestamps.csv", "frame,t_ns\n0,100\n1,abc\n");
  r = ReadImageFolder(dir.path());
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("timestamps.csv:3:"), std::string::npos) << r.error().message;
  dir.Write("timestamps.csv", "frame,t_ns\n0,100\n0,200\n");
  r = ReadImageFolder(dir.path());
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("timestamps.csv:3: duplicate frame 0"), std::string::npos);
  dir.Write("timestamps.csv", "t_ns,frame\n");
  r = ReadImageFolder(dir.path());
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("timestamps.csv:1: header"), std::string::npos);
  std::filesystem::remove(dir.path() + "/timestamps.csv");
  dir.Write("0/007.png", "");
  r = ReadImageFolder(dir.path());
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("007.png: zero-padded"), std::string::npos) << r.error().message;
  std::filesystem::remove(dir.path() + "/0/007.png");
  dir.Write("0/7.png", "");
  r = ReadImageFolder(dir.path());
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->frame_numbers, std::vector<int64_t>{7});
  EXPECT_TRUE(r->t_ns.empty());
}

}  // namespace
}  // namespace mct
