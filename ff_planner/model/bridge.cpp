// ff_planner_bridge: URDF -> pinocchio::ModelTpl<casadi::SX> -> serialized casadi::Function files.
//
// The pip `pin` wheel has no `pinocchio.casadi` Python module, but it ships Pinocchio's C++
// CasADi autodiff headers. This one executable parses a URDF at run time (one build serves
// every robot), casts the model to casadi::SX, runs Pinocchio's algorithms symbolically and
// writes each result as a casadi::Function that Python loads with casadi.Function.load.
//
// Gravity is set to zero: the chaser is in orbit (free fall), see build_numeric_model.
// Conventions (those of Pinocchio):
//   q   configuration, size nq (planar root: x, y, cos th, sin th; free-flyer root: x, y, z,
//       qx, qy, qz, qw), then the arm joints in URDF order;
//   v   generalized velocity, size nv; the root-joint part is the base twist expressed in the
//       base's LOCAL frame (linear first, then angular);
//   SI units throughout (m, rad, kg, s, N, N m).
//
// Functions written (name: inputs -> outputs):
//   aba:             q, v, tau -> a            forward dynamics  M(q) a + b(q, v) = tau
//   rnea:            q, v, a -> tau            inverse dynamics
//   crba:            q -> M                    joint-space inertia (full symmetric nv x nv)
//   nle:             q, v -> b                 nonlinear effects b = C(q, v) v + g(q)
//   ccrba:           q, v -> Ag, hg, com       centroidal momentum matrix (6 x nv, linear rows
//                                              first), centroidal momentum hg = Ag v about the
//                                              centre of mass with world-aligned axes, com (world)
//   com:             q -> com, vcom            centre of mass position (world) ... (vcom needs v)
//   kinetic_energy:  q, v -> T                 T = 1/2 v^T M v  [J]
//   integrate:       q, dv -> q_next           q (+) dv on the configuration manifold
//   difference:      q0, q1 -> dv              q1 (-) q0 in the tangent space
//   frame_placement_<k>: q -> p, R             world position (3) and rotation (3x3) of frame k
//   frame_velocity_<k>:  q, v -> v_lin, v_ang  spatial velocity of frame k, LOCAL_WORLD_ALIGNED
//   joint_placement_<j>: q -> p, R             world placement of joint j (j = 1 .. njoints-1)
// plus manifest.json: bridge version, model sizes, names and the index of every frame/joint.
//
// Usage:
//   ff_planner_bridge --version
//   ff_planner_bridge --urdf PATH|- --root planar|free_flyer --out DIR [--frames a,b,...]
// `--urdf -` reads the URDF XML from standard input. Without --frames every frame but
// "universe" is exported. Exit code 0 on success, 2 on bad arguments or URDF, 1 otherwise.

#include <pinocchio/autodiff/casadi.hpp>

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/center-of-mass.hpp>
#include <pinocchio/algorithm/centroidal.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/energy.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/parsers/urdf.hpp>

#include <casadi/casadi.hpp>

#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace
{

// Bump whenever the set of functions, their signatures or their meaning changes: the Python
// cache is keyed by this string.
constexpr const char * kBridgeVersion = "ff_planner_bridge/2";

using SX = casadi::SX;
using ADModel = pinocchio::ModelTpl<SX>;
using ADData = pinocchio::DataTpl<SX>;
using ADVector = ADModel::VectorXs;

struct UsageError : std::runtime_error
{
  using std::runtime_error::runtime_error;
};

struct Options
{
  std::string urdf;  // path, or "-" for stdin
  std::string root;  // "planar" or "free_flyer"
  std::string out;
  std::vector<std::string> frames;  // empty: all but "universe"
};

std::vector<std::string> split_csv(const std::string & s)
{
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ','))
  {
    if (!item.empty())
      out.push_back(item);
  }
  return out;
}

Options parse_args(int argc, char ** argv)
{
  Options o;
  for (int i = 1; i < argc; ++i)
  {
    const std::string a = argv[i];
    auto value = [&](const char * flag) -> std::string {
      if (i + 1 >= argc)
        throw UsageError(std::string("missing value after ") + flag);
      return argv[++i];
    };
    if (a == "--urdf")
      o.urdf = value("--urdf");
    else if (a == "--root")
      o.root = value("--root");
    else if (a == "--out")
      o.out = value("--out");
    else if (a == "--frames")
      o.frames = split_csv(value("--frames"));
    else
      throw UsageError("unknown argument '" + a + "'");
  }
  if (o.urdf.empty() || o.root.empty() || o.out.empty())
    throw UsageError("--urdf, --root and --out are required");
  if (o.root != "planar" && o.root != "free_flyer")
    throw UsageError("--root must be 'planar' or 'free_flyer', got '" + o.root + "'");
  return o;
}

pinocchio::Model build_numeric_model(const Options & o)
{
  pinocchio::Model model;
  std::string xml;
  if (o.urdf == "-")
  {
    xml.assign(std::istreambuf_iterator<char>(std::cin), std::istreambuf_iterator<char>());
  }
  else
  {
    std::ifstream in(o.urdf);
    if (!in)
      throw UsageError("cannot read URDF file '" + o.urdf + "'");
    xml.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  try
  {
    if (o.root == "planar")
      pinocchio::urdf::buildModelFromXML(xml, pinocchio::JointModelPlanar(), model);
    else
      pinocchio::urdf::buildModelFromXML(xml, pinocchio::JointModelFreeFlyer(), model);
  }
  catch (const std::exception & e)
  {
    throw UsageError("URDF '" + o.urdf + "' could not be parsed: " + e.what());
  }
  // Orbit: the chaser is in free fall, so no gravity acts in the (orbiting, translating)
  // inertial planning frame. Pinocchio's default is -9.81 m/s^2 along z.
  model.gravity.setZero();
  return model;
}

SX to_sx(const ADVector & v)
{
  SX out;
  pinocchio::casadi::copy(v, out);
  return out;
}

template<typename Derived>
SX mat_to_sx(const Eigen::MatrixBase<Derived> & m)
{
  SX out;
  pinocchio::casadi::copy(m, out);
  return out;
}

ADVector sym_vector(const SX & s)
{
  ADVector v(s.size1());
  for (casadi_int i = 0; i < s.size1(); ++i)
    v[i] = s(i);
  return v;
}

std::string json_escape(const std::string & s)
{
  std::string out;
  for (char c : s)
  {
    if (c == '"' || c == '\\')
    {
      out += '\\';
      out += c;
    }
    else if (static_cast<unsigned char>(c) < 0x20)
      out += ' ';
    else
      out += c;
  }
  return out;
}

std::string json_string_list(const std::vector<std::string> & items)
{
  std::string out = "[";
  for (std::size_t i = 0; i < items.size(); ++i)
  {
    if (i)
      out += ", ";
    out += "\"" + json_escape(items[i]) + "\"";
  }
  return out + "]";
}

class Exporter
{
public:
  Exporter(const pinocchio::Model & model, const std::filesystem::path & out)
  : model_(model)
  , ad_model_(model.cast<SX>())
  , out_(out)
  , q_(SX::sym("q", model.nq))
  , v_(SX::sym("v", model.nv))
  , w_(SX::sym("w", model.nv))
  , q_ad_(sym_vector(q_))
  , v_ad_(sym_vector(v_))
  , w_ad_(sym_vector(w_))
  {
  }

  void save(
    const std::string & name,
    const std::vector<SX> & in,
    const std::vector<SX> & out,
    const std::vector<std::string> & in_names,
    const std::vector<std::string> & out_names)
  {
    casadi::Function f(name, in, out, in_names, out_names);
    f.save((out_ / (name + ".casadi")).string());
    written_.push_back(name);
  }

  void dynamics()
  {
    {
      ADData d(ad_model_);
      pinocchio::aba(ad_model_, d, q_ad_, v_ad_, w_ad_);
      save("aba", {q_, v_, w_}, {to_sx(d.ddq)}, {"q", "v", "tau"}, {"a"});
    }
    {
      ADData d(ad_model_);
      pinocchio::rnea(ad_model_, d, q_ad_, v_ad_, w_ad_);
      save("rnea", {q_, v_, w_}, {to_sx(d.tau)}, {"q", "v", "a"}, {"tau"});
    }
    {
      ADData d(ad_model_);
      pinocchio::crba(ad_model_, d, q_ad_);
      // crba fills the upper triangle only.
      ADModel::MatrixXs M = d.M;
      M.triangularView<Eigen::StrictlyLower>() = M.transpose().triangularView<Eigen::StrictlyLower>();
      save("crba", {q_}, {mat_to_sx(M)}, {"q"}, {"M"});
    }
    {
      ADData d(ad_model_);
      pinocchio::nonLinearEffects(ad_model_, d, q_ad_, v_ad_);
      save("nle", {q_, v_}, {to_sx(d.nle)}, {"q", "v"}, {"b"});
    }
  }

  void momentum_and_energy()
  {
    {
      ADData d(ad_model_);
      pinocchio::ccrba(ad_model_, d, q_ad_, v_ad_);
      SX hg = vertcat(mat_to_sx(d.hg.linear()), mat_to_sx(d.hg.angular()));
      save(
        "ccrba", {q_, v_}, {mat_to_sx(d.Ag), hg, mat_to_sx(d.com[0])}, {"q", "v"},
        {"Ag", "hg", "com"});
    }
    {
      ADData d(ad_model_);
      pinocchio::centerOfMass(ad_model_, d, q_ad_, v_ad_);
      save("com", {q_, v_}, {mat_to_sx(d.com[0]), mat_to_sx(d.vcom[0])}, {"q", "v"}, {"com", "vcom"});
    }
    {
      ADData d(ad_model_);
      SX T = pinocchio::computeKineticEnergy(ad_model_, d, q_ad_, v_ad_);
      save("kinetic_energy", {q_, v_}, {T}, {"q", "v"}, {"T"});
    }
  }

  void configuration_space()
  {
    ADVector qn(model_.nq);
    pinocchio::integrate(ad_model_, q_ad_, w_ad_, qn);
    save("integrate", {q_, w_}, {to_sx(qn)}, {"q", "dv"}, {"q_next"});

    SX q1 = SX::sym("q1", model_.nq);
    ADVector dv(model_.nv);
    pinocchio::difference(ad_model_, q_ad_, sym_vector(q1), dv);
    save("difference", {q_, q1}, {to_sx(dv)}, {"q0", "q1"}, {"dv"});
  }

  void frames(const std::vector<pinocchio::FrameIndex> & ids)
  {
    ADData d(ad_model_);
    pinocchio::forwardKinematics(ad_model_, d, q_ad_, v_ad_);
    pinocchio::updateFramePlacements(ad_model_, d);
    for (const auto id : ids)
    {
      const std::string k = std::to_string(id);
      const auto & M = d.oMf[id];
      save(
        "frame_placement_" + k, {q_}, {mat_to_sx(M.translation()), mat_to_sx(M.rotation())},
        {"q"}, {"p", "R"});
      const auto vel =
        pinocchio::getFrameVelocity(ad_model_, d, id, pinocchio::LOCAL_WORLD_ALIGNED);
      save(
        "frame_velocity_" + k, {q_, v_}, {mat_to_sx(vel.linear()), mat_to_sx(vel.angular())},
        {"q", "v"}, {"v_lin", "v_ang"});
    }
    for (pinocchio::JointIndex j = 1; j < static_cast<pinocchio::JointIndex>(model_.njoints); ++j)
    {
      const auto & M = d.oMi[j];
      save(
        "joint_placement_" + std::to_string(j), {q_},
        {mat_to_sx(M.translation()), mat_to_sx(M.rotation())}, {"q"}, {"p", "R"});
    }
  }

  void manifest(const std::string & root, const std::vector<pinocchio::FrameIndex> & ids) const
  {
    std::vector<std::string> joint_names(model_.names.begin(), model_.names.end());
    std::vector<std::string> frame_names;
    std::string frame_ids = "[";
    for (std::size_t i = 0; i < ids.size(); ++i)
    {
      frame_names.push_back(model_.frames[ids[i]].name);
      frame_ids += (i ? ", " : "") + std::to_string(ids[i]);
    }
    frame_ids += "]";
    std::ofstream m(out_ / "manifest.json");
    m << "{\n"
      << "  \"bridge_version\": \"" << kBridgeVersion << "\",\n"
      << "  \"root_joint\": \"" << root << "\",\n"
      << "  \"nq\": " << model_.nq << ",\n"
      << "  \"nv\": " << model_.nv << ",\n"
      << "  \"njoints\": " << model_.njoints << ",\n"
      << "  \"joint_names\": " << json_string_list(joint_names) << ",\n"
      << "  \"frame_names\": " << json_string_list(frame_names) << ",\n"
      << "  \"frame_ids\": " << frame_ids << ",\n"
      << "  \"functions\": " << json_string_list(written_) << "\n"
      << "}\n";
  }

private:
  const pinocchio::Model & model_;
  ADModel ad_model_;
  std::filesystem::path out_;
  SX q_, v_, w_;
  ADVector q_ad_, v_ad_, w_ad_;
  std::vector<std::string> written_;
};

std::vector<pinocchio::FrameIndex>
select_frames(const pinocchio::Model & model, const std::vector<std::string> & names)
{
  std::vector<pinocchio::FrameIndex> ids;
  if (names.empty())
  {
    for (pinocchio::FrameIndex i = 0; i < model.frames.size(); ++i)
      if (model.frames[i].name != "universe")
        ids.push_back(i);
    return ids;
  }
  for (const auto & n : names)
  {
    if (!model.existFrame(n))
      throw UsageError("frame '" + n + "' is not in the URDF model");
    ids.push_back(model.getFrameId(n));
  }
  return ids;
}

} // namespace

int main(int argc, char ** argv)
{
  if (argc == 2 && std::string(argv[1]) == "--version")
  {
    std::cout << kBridgeVersion << " (casadi " << casadi::CasadiMeta::version() << ")\n";
    return 0;
  }
  try
  {
    const Options o = parse_args(argc, argv);
    const pinocchio::Model model = build_numeric_model(o);
    const auto ids = select_frames(model, o.frames);
    std::filesystem::create_directories(o.out);
    Exporter ex(model, o.out);
    ex.dynamics();
    ex.momentum_and_energy();
    ex.configuration_space();
    ex.frames(ids);
    ex.manifest(o.root, ids);
    return 0;
  }
  catch (const UsageError & e)
  {
    std::cerr << "ff_planner_bridge: " << e.what() << "\n";
    return 2;
  }
  catch (const std::exception & e)
  {
    std::cerr << "ff_planner_bridge: failed: " << e.what() << "\n";
    return 1;
  }
}
