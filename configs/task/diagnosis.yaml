# Six-class diagnosis: every class of the dataset is its own class.
name: diagnosis
merge: null          # no merging: class names are the dataset's
