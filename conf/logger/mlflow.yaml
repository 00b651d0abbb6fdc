# MLflow tracking (pip install 'revlight[mlflow]').
mlflow:
  name: mlflow              # lightning MLFlowLogger
  experiment_name: revlight # MLflow experiment
  run_name: null            # run name (null: MLflow's)
  tracking_uri: null        # tracking server or store (null: output_dir/mlruns, a local file store)
