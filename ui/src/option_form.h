#pragma once
// A form over some fields of an option table (common/option_table.h): one widget per field
// (number: spin box with the table's range; integer: spin box; bool: check box; text: combo
// box of the given choices, else a line edit), named after the field (objectName), with the
// table's help, unit and range as tooltip. Apply() sets the fields through the table, so the
// GUI reads a value as `--set name=value` would. Private to ui/. Thread-safety: GUI thread.

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <QCheckBox>
#include <QComboBox>
#include <QDoubleSpinBox>
#include <QFormLayout>
#include <QLineEdit>
#include <QSpinBox>

#include "mirrorcap/common/option_table.h"

namespace mirrorcap::ui {

template <class T>
class OptionForm {
 public:
  explicit OptionForm(const OptionTable<T>& table) : table_(table) {}

  // Adds the field `name` as a row of `form` (label `label`); null if the table lacks it.
  QWidget* Add(QFormLayout* form, const std::string& name, const QString& label,
               const QStringList& choices = {}, int decimals = 2) {
    const auto* f = table_.Find(name);
    if (!f) return nullptr;
    const T defaults{};
    const nlohmann::json d = f->get(defaults);
    QWidget* w = nullptr;
    const auto bound = [](double x) { return std::isinf(x) ? std::copysign(1e9, x) : x; };
    switch (f->kind) {
      case OptionKind::kNumber: {
        auto* s = new QDoubleSpinBox(form->parentWidget());
        // Enough decimals that the default shows (and is read back) exactly.
        const double x = d.get<double>();
        while (decimals < 6 && std::abs(x * std::pow(10.0, decimals) -
                                        std::round(x * std::pow(10.0, decimals))) > 1e-9)
          ++decimals;
        s->setDecimals(decimals);
        const double step = std::pow(10.0, -decimals);
        s->setRange(bound(f->range.lo) + (f->range.lo_open ? step : 0),
                    bound(f->range.hi) - (f->range.hi_open ? step : 0));
        s->setValue(d.get<double>());
        w = s;
        break;
      }
      case OptionKind::kInteger: {
        auto* s = new QSpinBox(form->parentWidget());
        s->setRange(int(std::max(-1e9, bound(f->range.lo))), int(std::min(1e9, bound(f->range.hi))));
        s->setValue(d.get<int>());
        w = s;
        break;
      }
      case OptionKind::kBool: {
        auto* c = new QCheckBox(form->parentWidget());
        c->setChecked(d.get<bool>());
        w = c;
        break;
      }
      case OptionKind::kText: {
        if (!choices.isEmpty()) {
          auto* c = new QComboBox(form->parentWidget());
          c->addItems(choices);
          c->setCurrentText(QString::fromStdString(d.get<std::string>()));
          w = c;
        } else {
          auto* e = new QLineEdit(QString::fromStdString(d.get<std::string>()), form->parentWidget());
          w = e;
        }
        break;
      }
    }
    w->setObjectName(QString::fromStdString(name));
    QString tip = QString::fromStdString(f->help) + "\n" + QString::fromStdString(name);
    if (f->kind == OptionKind::kNumber || f->kind == OptionKind::kInteger)
      tip += QStringLiteral(" in %1 %2").arg(QString::fromStdString(f->range.Text()),
                                             QString::fromStdString(f->unit));
    tip += QStringLiteral(", default %1").arg(QString::fromStdString(d.dump()));
    w->setToolTip(tip.trimmed());
    form->addRow(label, w);
    rows_.push_back({f, w});
    return w;
  }

  // Sets every field of the form on `t` through the table. "" or what is wrong (the field).
  std::string Apply(T* t) const {
    for (const Row& r : rows_) {
      nlohmann::json v;
      if (auto* s = qobject_cast<QDoubleSpinBox*>(r.widget)) v = s->value();
      else if (auto* i = qobject_cast<QSpinBox*>(r.widget)) v = i->value();
      else if (auto* c = qobject_cast<QCheckBox*>(r.widget)) v = c->isChecked();
      else if (auto* b = qobject_cast<QComboBox*>(r.widget)) v = b->currentText().toStdString();
      else if (auto* e = qobject_cast<QLineEdit*>(r.widget)) v = e->text().trimmed().toStdString();
      const std::string err = r.field->set(*t, v);
      if (!err.empty()) return r.field->name + " " + err;
    }
    std::string why;
    if (!table_.CheckRanges(*t, &why)) return why;
    return "";
  }

 private:
  struct Row {
    const typename OptionTable<T>::Field* field;
    QWidget* widget;
  };
  const OptionTable<T>& table_;
  std::vector<Row> rows_;
};

}  // namespace mirrorcap::ui
