#include "trainer/cli/amo_cli.h"

#include <memory>
#include <string>

#include "motion_data/amo/amo_dataset_build.h"
#include "trainer/trainer.h"

namespace mimicpool {

void AddAmoCommands(CLI::App& app, CLI::App& /*bench*/, Commands& commands) {
  CLI::App* amo = app.add_subcommand("amo", "AMO: the double-support dataset and the AMO module");
  amo->require_subcommand(1);

  auto d = std::make_shared<AmoDatasetOptions>();
  CLI::App* ds = amo->add_subcommand(
      "dataset", "solve AMO's double-support problem for sampled commands and arm poses (resumable)");
  ds->add_option("--out", d->out, "the AMO dataset (HDF5), written atomically at the end")->required();
  ds->add_option("--samples", d->samples, "commands to solve")->capture_default_str();
  ds->add_option("--arm-motions", d->arm_motions, "motion datasets whose frames give the arm poses")
      ->capture_default_str();
  ds->add_option("--seed", d->seed, "sample i is drawn from (seed, i)")->capture_default_str();
  ds->add_option("--hold", d->hold_s, "seconds each solved pose is held in MuJoCo (0: no hold check)")
      ->capture_default_str();
  ds->add_option("--robot", d->robot_config, "robot config")->capture_default_str();
  ds->add_option("--height", d->ranges.height, "base-height command range MIN MAX (m)")->expected(2);
  ds->add_option("--roll", d->ranges.roll, "torso roll command range MIN MAX (rad)")->expected(2);
  ds->add_option("--pitch", d->ranges.pitch, "torso pitch command range MIN MAX (rad)")->expected(2);
  ds->add_option("--yaw", d->ranges.yaw, "torso yaw command range MIN MAX (rad)")->expected(2);
  ds->add_flag("--restart", d->restart, "ignore the journal of an interrupted run and start over");
  commands.push_back({ds, [d] { return BuildAmoDataset(*d); }});

  auto f = std::make_shared<AmoFitOptions>();
  CLI::App* fit = amo->add_subcommand("fit", "train AMO's module on an AMO dataset and export it");
  fit->add_option("--data", f->data, "the AMO dataset (mimicpool amo dataset)")->required();
  fit->add_option("--out", f->out, "output directory (module.pt, module.h5, fit.csv, report)")->required();
  fit->add_option("--epochs", f->epochs, "passes over the training rows")->capture_default_str();
  fit->add_option("--batch", f->batch, "minibatch size")->capture_default_str();
  fit->add_option("--lr", f->lr, "Adam learning rate")->capture_default_str();
  fit->add_option("--val-share", f->val_share, "held-out share of the solved rows")->capture_default_str();
  fit->add_option("--seed", f->seed, "random seed (split, initialisation, batches)")->capture_default_str();
  commands.push_back({fit, [f] { return AmoFit(*f); }});
}

}  // namespace mimicpool
