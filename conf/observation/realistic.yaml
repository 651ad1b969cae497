# @package env
# A robot cannot know it misheard: a mismatch shows only once ELD has revealed it by negating.
observation: realistic
