// Paper-style Markdown table of mean (std) ATE per method and sequence.
#include "furrow/eval/table.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "furrow/common/error.hpp"

namespace furrow::eval {

namespace {

std::string trim(const std::string& s) {
  const auto a = s.find_first_not_of(" \t\r");
  if (a == std::string::npos) return {};
  const auto b = s.find_last_not_of(" \t\r");
  return s.substr(a, b - a + 1);
}

std::string lower(std::string s) {
  for (char& c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

void pushUnique(std::vector<std::string>& v, const std::string& s) {
  if (std::find(v.begin(), v.end(), s) == v.end()) v.push_back(s);
}

std::string fmt(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

}  // namespace

std::vector<RunRecord> readRunRecords(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InvalidInput(path + ": cannot open file");
  std::vector<RunRecord> out;
  std::string line;
  std::size_t n = 0;
  bool first_data = true;
  while (std::getline(in, line)) {
    ++n;
    const std::string t = trim(line);
    if (t.empty() || t[0] == '#') continue;
    std::vector<std::string> f;
    std::stringstream ss(t);
    std::string tok;
    while (std::getline(ss, tok, ',')) f.push_back(trim(tok));
    if (f.size() != 3)
      throw InvalidInput(path + ":" + std::to_string(n) + ": expected 3 columns (method,sequence,ate_m), got " +
                         std::to_string(f.size()));
    if (first_data && lower(f[0]) == "method") {
      first_data = false;
      continue;
    }
    first_data = false;
    if (f[0].empty() || f[1].empty()) throw InvalidInput(path + ":" + std::to_string(n) + ": empty method or sequence");
    RunRecord r{f[0], f[1], std::nullopt};
    const std::string v = lower(f[2]);
    if (v != "lost" && v != "fail" && v != "failed" && v != "nan") {
      char* end = nullptr;
      const double x = std::strtod(f[2].c_str(), &end);
      if (end == f[2].c_str() || *end != '\0' || !std::isfinite(x) || x < 0)
        throw InvalidInput(path + ":" + std::to_string(n) + ": ATE '" + f[2] +
                           "' is not a non-negative number (or lost/fail/nan)");
      r.ate_m = x;
    }
    out.push_back(std::move(r));
  }
  if (out.empty()) throw InvalidInput(path + ": no runs in file");
  return out;
}

std::map<std::pair<std::string, std::string>, CellStats> tableCells(const std::vector<RunRecord>& runs) {
  std::map<std::pair<std::string, std::string>, std::vector<double>> values;
  std::map<std::pair<std::string, std::string>, CellStats> cells;
  for (const auto& r : runs) {
    auto& c = cells[{r.sequence, r.method}];
    ++c.runs;
    if (r.ate_m)
      values[{r.sequence, r.method}].push_back(*r.ate_m);
    else
      ++c.failed;
  }
  for (auto& [key, c] : cells) {
    const auto it = values.find(key);
    if (it == values.end()) continue;
    const auto& v = it->second;
    double m = 0;
    for (double x : v) m += x;
    m /= double(v.size());
    double s = 0;
    for (double x : v) s += (x - m) * (x - m);
    c.mean = m;
    c.std = v.size() > 1 ? std::sqrt(s / double(v.size() - 1)) : 0.0;
  }
  return cells;
}

std::string markdownTable(const std::vector<RunRecord>& runs, const TableOptions& opt) {
  std::vector<std::string> methods, sequences;
  for (const auto& r : runs) {
    pushUnique(methods, r.method);
    pushUnique(sequences, r.sequence);
  }
  if (opt.baseline && std::find(methods.begin(), methods.end(), *opt.baseline) == methods.end())
    throw InvalidInput("baseline method '" + *opt.baseline + "' is not in the results");
  const auto cells = tableCells(runs);
  auto cell = [&](const std::string& s, const std::string& m) -> const CellStats* {
    const auto it = cells.find({s, m});
    return it == cells.end() || it->second.runs == it->second.failed ? nullptr : &it->second;
  };
  std::vector<std::string> others;
  for (const auto& m : methods)
    if (opt.baseline && m != *opt.baseline) others.push_back(m);

  std::ostringstream o;
  o << "| Sequence |";
  for (const auto& m : methods) o << ' ' << m << " |";
  for (const auto& m : others) o << " " << m << " vs " << *opt.baseline << " |";
  o << "\n|---|";
  for (std::size_t i = 0; i < methods.size() + others.size(); ++i) o << "---:|";
  o << '\n';

  auto relChange = [&](double v, double base) -> std::string {
    if (!(base > 0)) return "n/a";
    char buf[32];
    std::snprintf(buf, sizeof buf, "%+.1f %%", 100.0 * (v - base) / base);
    return buf;
  };
  std::map<std::string, std::vector<double>> per_method_means;
  for (const auto& s : sequences) {
    double best = std::numeric_limits<double>::infinity();
    for (const auto& m : methods)
      if (const auto* c = cell(s, m)) best = std::min(best, std::stod(fmt(c->mean, opt.digits)));
    o << "| " << s << " |";
    for (const auto& m : methods) {
      const auto it = cells.find({s, m});
      const CellStats* c = cell(s, m);
      std::string txt;
      if (!c) {
        txt = it == cells.end() ? "–" : "lost";
      } else {
        const std::string mean = fmt(c->mean, opt.digits);
        txt = mean + " (" + fmt(c->std, opt.digits) + ")";
        if (std::stod(mean) == best) txt = "**" + txt + "**";
        per_method_means[m].push_back(c->mean);
      }
      if (it != cells.end() && it->second.failed > 0 && c)
        txt += " [" + std::to_string(it->second.failed) + "/" + std::to_string(it->second.runs) + " lost]";
      o << ' ' << txt << " |";
    }
    for (const auto& m : others) {
      const CellStats* c = cell(s, m);
      const CellStats* b = cell(s, *opt.baseline);
      o << ' ' << (c && b ? relChange(c->mean, b->mean) : "n/a") << " |";
    }
    o << '\n';
  }
  // Mean over sequences, only for methods with a result on every sequence.
  if (sequences.size() > 1) {
    std::map<std::string, double> mean_of;
    double best = std::numeric_limits<double>::infinity();
    for (const auto& m : methods) {
      const auto& v = per_method_means[m];
      if (v.size() != sequences.size()) continue;
      double s = 0;
      for (double x : v) s += x;
      mean_of[m] = s / double(v.size());
      best = std::min(best, std::stod(fmt(mean_of[m], opt.digits)));
    }
    o << "| *mean* |";
    for (const auto& m : methods) {
      const auto it = mean_of.find(m);
      if (it == mean_of.end()) {
        o << " – |";
        continue;
      }
      const std::string v = fmt(it->second, opt.digits);
      o << ' ' << (std::stod(v) == best ? "**" + v + "**" : v) << " |";
    }
    for (const auto& m : others) {
      const auto a = mean_of.find(m), b = mean_of.find(*opt.baseline);
      o << ' ' << (a != mean_of.end() && b != mean_of.end() ? relChange(a->second, b->second) : "n/a") << " |";
    }
    o << '\n';
  }
  o << "\nATE RMSE [m], mean (sample std) over runs; best per sequence in bold.";
  if (opt.baseline) o << " Relative change: (method - " << *opt.baseline << ") / " << *opt.baseline << ".";
  o << '\n';
  return o.str();
}

}  // namespace furrow::eval
