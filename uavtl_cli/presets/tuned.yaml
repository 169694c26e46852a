# Learner preset "tuned": uavtl's shipped default, the training config that `uavtl train`
# uses when no preset is named. It sets no key: every value is the schema's default
# (uavtl_cli/config/training.py, TRAIN_SCHEMA; the table in docs/training.md).
#
# Where the default departs from the paper, and the measurement that decided each departure:
# docs/model.md, section 13 ("Departures from the paper"). The paper's own values: paper.yaml.
#
#   uavtl train --band sub6 --learner tuned      # the same run as `uavtl train --band sub6`
{}
